"""``solve-gait --tray`` as a library call: coupled problem in, :class:`~coretray_cli.coupled.result.CoupledRun` out."""

from __future__ import annotations

from typing import Callable, Sequence

from coretray_cli.coupled.result import CoupledRun
from coretray_cli.gait.collocation import HermiteSimpson
from coretray_cli.gait.defaults import DEFAULT_INTERVALS, SWEEP_START
from coretray_cli.gait.refine import MeshRefinement
from coretray_cli.gait.solver import GaitSolver
from coretray_cli.gait.sweep import sweep


def run_coupled_gait(problem, tls: Sequence[float], *, n_intervals: int = DEFAULT_INTERVALS, warm: bool = True,
                     start: float | None = SWEEP_START, progress: Callable[[int], None] | None = None,
                     tray_path: str = "", refinement: MeshRefinement | None = MeshRefinement(),
                     controls: str = "linear", second_pass: bool = True, elastic: bool = True) -> CoupledRun:
    """Solve the coupled gait ``problem`` for every TL of ``tls`` (m) as solve-gait does (warm sweep
    from ``start``, ``second_pass``, ``refinement`` of each gait from ``n_intervals``, checks) and give
    each TL without a checked gait its ``elastic`` answer (:mod:`coretray_cli.coupled.elastic`).
    ``controls`` as solve-gait's; ``progress(n)`` is called as TLs are done; ``tray_path`` is recorded."""
    for tl in tls:
        problem.check_step_length(tl)
    method = HermiteSimpson(n_intervals, controls=controls)
    solver = GaitSolver(problem, n_intervals, method=method, refinement=refinement)
    res = sweep(solver, tls, warm=warm, start=start, second_pass=second_pass, elastic=elastic, progress=progress)
    return CoupledRun(problem, res, warm, n_intervals, solver.build_time_s + res.elastic_build_time_s, "none",
                      refinement, solver.sizes_built, method.description, warm and second_pass, tray_path)
