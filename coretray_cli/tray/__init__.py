"""The ball-tray system: geometry, alpha(theta), tilt input, dynamics and simulation.

Modules: :mod:`.formula` (safe alpha formula parser), :mod:`.alpha` (rail
profiles), :mod:`.geometry` (paths and frames), :mod:`.tilt` (hall counts, tilt
logs, smoothing), :mod:`.dynamics` (Lagrangian -> casadi functions) and
:mod:`.simulate` (integration with end-stop events).
"""
