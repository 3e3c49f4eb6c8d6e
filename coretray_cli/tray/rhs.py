"""The ball's free acceleration in the integrators' warped time, as casadi expressions.

Every engine integrates the theta equation of :mod:`coretray_cli.tray.dynamics`
in a warped time ``tau`` with parameters ``p = [c, t_a, delta, h, ...]``:

    t = t_a + delta min(tau, 1) + h max(tau - 1, 0)        (s)

so the outputs at ``tau = 1, 2, ..., K`` are the times ``t_a + delta``, ``+ h``,
``+ 2 h``, ...: one integrator per output count K serves every chunk of a
uniformly sampled grid, whether it starts on a sample or at an event between
samples. With ``delta = h = 1`` the warp is plain time from ``t_a``.

The tilt phi(t) (rad) comes from the smoothed tilt spline, clamped to its span;
generated C reads it instead from the spline's polynomial table in memory
(:class:`~coretray_cli.tray.tilt.PolyTable`), whose span and layout are then in
``p[4:9]``.
"""

from __future__ import annotations

from typing import Any, Optional

import casadi as ca
import numpy as np


def warped_time(tau: Any, p: Any) -> Any:
    """t (s) at integrator time ``tau``: ``p[1] + p[2] min(tau, 1) + p[3] max(tau - 1, 0)``."""
    return p[1] + p[2] * ca.fmin(tau, 1) + p[3] * ca.fmax(tau - 1, 0)


def warp_rate(tau: Any, p: Any) -> Any:
    """dt/dtau (s per unit of tau): ``delta = p[2]`` over the first unit, ``h = p[3]`` after."""
    return ca.if_else(tau <= 1, p[2], p[3])


class FreeAcceleration:
    """thetaddot (rad/s^2) of the ball under the tilt, ``acc(t, theta, thetadot, c, p)``.

    Parameters
    ----------
    dyn : the tray's :class:`~coretray_cli.tray.dynamics.TrayDynamics`.
    spline : the tilt (:class:`~coretray_cli.tray.tilt.TiltSpline`).
    table, capacity : the tilt's polynomial table and the size of the placeholder
        its coefficients are read through in generated code (see
        :mod:`coretray_cli.tray.codegen`); None to read the spline.
    """

    def __init__(self, dyn: Any, spline: Any, table: Optional[Any] = None, capacity: int = 0):
        self.dyn, self.spline, self.table, self.capacity = dyn, spline, table, capacity
        self._placeholder: Any = None

    def tilt(self, t: Any, p: Any = None) -> Any:
        """phi, phidot, phiddot (rad, rad/s, rad/s^2) at t (s), clamped to the tilt's span:
        from the table (span and layout in ``p[4:9]``) when there is one and ``p`` is
        given, else from the spline."""
        if p is not None and self.table is not None:
            if self._placeholder is None:
                # distinct values, so the constant is kept whole; replaced in the C source
                self._placeholder = ca.MX(ca.DM(np.linspace(1.0, 2.0, self.capacity)))
            tc = ca.fmin(ca.fmax(t, p[4]), p[5])
            return self.table.casadi(tc, self._placeholder, p[6], p[7], p[8])
        s = self.spline
        tc = ca.fmin(ca.fmax(t, s.t_start), s.t_end)
        return s.casadi_tilt()(tc)

    def __call__(self, t: Any, theta: Any, thetadot: Any, c: Any, p: Any = None) -> Any:
        """thetaddot (rad/s^2) at t (s) for rolling resistance c (N m s/rad)."""
        tilt = self.tilt(t, p)
        return self.dyn.theta_ddot(theta, thetadot, tilt[0], tilt[1], tilt[2], c)

    def function(self) -> ca.Function:
        """``acc(t, theta, thetadot, c)`` as a Function (tilt from the spline)."""
        ts, th, thd, c = (ca.MX.sym(n) for n in ("t", "theta", "thetadot", "c"))
        return ca.Function("acc", [ts, th, thd, c], [self(ts, th, thd, c)])


__all__ = ["warped_time", "warp_rate", "FreeAcceleration"]
