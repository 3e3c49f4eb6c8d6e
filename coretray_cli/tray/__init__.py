"""The ball-tray system: geometry, alpha(theta), tilt input, dynamics and simulation.

Modules: :mod:`.formula` (safe alpha formula parser), :mod:`.alpha` (rail
profiles), :mod:`.geometry` (paths and frames), :mod:`.tilt` (hall counts, tilt
logs, smoothing), :mod:`.dynamics` (Lagrangian -> casadi functions),
:mod:`.simulate` (:func:`~.simulate.simulate_tray` and its ``METHODS`` table),
the integration engines :mod:`.onestep` (erk, rosenbrock) and :mod:`.cvodes`
(bdf, adams) over :mod:`.engine`, with the end-stop rule in :mod:`.endstop`, the
warped-time right-hand side in :mod:`.rhs` and the generated C and its disk
cache in :mod:`.codegen`; :mod:`.initial` (the initial state from a track) and
:mod:`.stage` (the simulate-tray stage).
"""
