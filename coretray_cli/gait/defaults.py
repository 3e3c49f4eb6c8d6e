"""Default settings of the gait solver, in a module of plain numbers.

The command line quotes them in its help texts without importing the solver (casadi).
Each is explained where it is used.
"""

#: Starting mesh (intervals per step); :mod:`~coretray_cli.gait.refine` refines it where needed.
DEFAULT_INTERVALS = 64
#: Tolerance of ``local_defect`` (rad, rad/s; m, m/s where d_t is a state).
DEFAULT_DEFECT_TOL = 1e-3
#: Largest refined mesh (intervals).
MAX_INTERVALS = 512
#: The step length (m) a sweep starts from (cold): the paper's TL = 0.3 m.
SWEEP_START = 0.3
#: The sweep's second pass re-solves a TL from a neighbour whose objective is lower by more than
#: IMPROVE_TRIGGER (relative) and keeps the new answer if it is lower by more than IMPROVE_MARGIN.
IMPROVE_TRIGGER = 0.2
IMPROVE_MARGIN = 0.01
