"""Identification from measured (or simulated) tray runs.

* :mod:`coretray_cli.identify.ps`: split the ball's sagittal coordinate x(t) into
  round trips and fit the pelvis path PS(s), a 5th-order polynomial in the
  normalised phase s in [0, 1] (paper Sec. VI-A; docs/model.md, walker).
* :mod:`coretray_cli.identify.damping`: the viscous rolling resistance c from a
  release from rest at constant tilt (paper Sec. V).
"""
