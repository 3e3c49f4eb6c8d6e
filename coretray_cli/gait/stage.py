"""The ``solve-gait`` stage as a library call: problem in, :class:`~coretray_cli.gait.result.GaitRun` out."""

from __future__ import annotations

from typing import Callable, Sequence

from coretray_cli.gait.collocation import HermiteSimpson
from coretray_cli.gait.defaults import DEFAULT_INTERVALS, SWEEP_START
from coretray_cli.gait.problem import GaitProblem
from coretray_cli.gait.refine import MeshRefinement
from coretray_cli.gait.result import GaitRun
from coretray_cli.gait.solver import GaitSolver
from coretray_cli.gait.sweep import sweep


def run_solve_gait(problem: GaitProblem, tls: Sequence[float], *, n_intervals: int = DEFAULT_INTERVALS,
                   warm: bool = True, start: float | None = SWEEP_START,
                   progress: Callable[[int], None] | None = None, ps_path: str = "",
                   refinement: MeshRefinement | None = MeshRefinement(), controls: str = "linear",
                   second_pass: bool = True, elastic: bool = True) -> GaitRun:
    """The ``solve-gait`` stage: solve ``problem`` at every TL of ``tls`` (m) from ``n_intervals``
    intervals, refine, check each answer, and give each TL without a gait its elastic answer.

    ``warm``: warm starts from the neighbours, starting cold at the TL nearest ``start`` (m);
    ``progress(n)`` as TLs are done; ``ps_path`` is recorded; ``refinement``: the mesh refinement
    (None: off).

    Every TL is checked against the legs' reach first (InputError, nothing solved).
    ``controls``: the inputs' representation ("linear" or "quadratic",
    :class:`~coretray_cli.gait.collocation.HermiteSimpson`); ``second_pass``: the sweep's
    second pass (:func:`~coretray_cli.gait.sweep.improve`); ``elastic``: the elastic answers
    (:mod:`~coretray_cli.gait.elastic`).
    """
    for tl in tls:
        problem.check_step_length(tl)
    method = HermiteSimpson(n_intervals, controls=controls)
    solver = GaitSolver(problem, n_intervals, method=method, refinement=refinement)
    res = sweep(solver, tls, warm=warm, start=start, second_pass=second_pass, elastic=elastic, progress=progress)
    return GaitRun(problem, res, warm, n_intervals, solver.build_time_s + res.elastic_build_time_s, ps_path,
                   refinement, solver.sizes_built, method.description, warm and second_pass)
