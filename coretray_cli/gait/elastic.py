"""Answers for step lengths without a gait: how far the mass would have to leave the tray's path.

When a step length has no gait that passes every check, the elastic problem frees d_t
from the path by a bound ``eps`` (``|d_t - d_t_des| <= eps`` along the step, the full
state and the rail force free) and minimises ``eps``: ``ps_deviation_needed``. Ipopt
finds a local minimum, so the value is an upper bound on the smallest deviation, and it
is checked: the gait problem with ``--ps-tolerance`` 1.01 eps is solved again, with the
usual objective, checks and mesh refinement, and must give a gait that passes them. The
inequality constraints and bounds active at the elastic answer (with nonzero multipliers)
name what stands in the way ("q_sw upper bound", "friction cone", ...).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from coretray_cli.gait.problem import GaitProblem
from coretray_cli.gait.refine import MeshRefinement
from coretray_cli.gait.solver import GaitSolution, GaitSolver, or_else

#: The tolerance of the check re-solve, as a multiple of the elastic answer.
VERIFY_FACTOR = 1.01
#: Placeholder tolerance (m) the check problem is built with; each solve sets its own band.
BUILD_TOLERANCE = 1e-3
#: The path-constraint row of the tolerance band.
BAND = "path tolerance band"


@dataclass
class ElasticAnswer:
    """The elastic answer to one step length.

    ``ps_deviation_needed`` (m): the smallest bound on ``|d_t - d_t_des|`` found for which a
    gait exists (a local answer: an upper bound); ``active``: constraints and bounds active
    at that answer; ``verified``: the gait problem with ``VERIFY_FACTOR`` times it gave a
    gait that passes every check (``gait``).
    """

    TL: float
    ps_deviation_needed: float
    active: list
    verified: bool
    elastic: GaitSolution
    gait: GaitSolution | None = None
    solve_time_s: float = 0.0
    notes: list = field(default_factory=list)
    exact: bool = False      # ``gait`` follows the path exactly (solved from this answer)

    @property
    def found(self) -> bool:
        return bool(self.elastic.feasible and np.isfinite(self.ps_deviation_needed))

    @property
    def value(self) -> float:
        """The elastic answer's quantity (here ``ps_deviation_needed``, m): smaller is better."""
        return self.ps_deviation_needed


def checked(sol: GaitSolution | None, refinement: MeshRefinement | None) -> bool:
    """True if ``sol`` is a gait that passes every check: feasible, valid strikes, one swing per step,
    local defect within the tolerance of ``refinement`` (if any)."""
    if sol is None or not sol.physically_valid:
        return False
    if refinement is not None and refinement.enabled:
        return bool(sol.local_defect <= refinement.tol)
    return True


class ElasticSolver:
    """The elastic problem and its check for one gait ``problem``, transcribed by ``method``, the check
    refined by ``refinement`` (NLPs built once per mesh size)."""

    def __init__(self, problem: GaitProblem, method, refinement: MeshRefinement | None):
        if problem.ps is None:
            raise ValueError("the elastic answer needs a pelvis path")
        self.problem = problem
        self.refinement = refinement
        self.elastic = GaitSolver(replace(problem, elastic=True, ps_tolerance=0.0, model=problem.model),
                                  method=method)
        self.check = GaitSolver(replace(problem, ps_tolerance=max(BUILD_TOLERANCE, problem.ps_tolerance),
                                        model=problem.model),
                                method=method, refinement=refinement)

    @property
    def build_time_s(self) -> float:
        return self.elastic.build_time_s + self.check.build_time_s

    def answer(self, TL: float, start: GaitSolution | None,
               exact: Callable[[GaitSolution], GaitSolution | None] | None = None) -> ElasticAnswer:
        """The elastic answer for ``TL`` (m), started from ``start`` (a solution of the gait
        problem: a neighbour's gait or the failed answer; None: the paper's guess).

        ``exact``: given the elastic solution, a checked gait on the path itself or None. Tried
        before the check at ``VERIFY_FACTOR`` times the deviation: a gait with none passes any
        bound, and the check is the slower solve. Its gait is the answer's ``gait`` (``exact``
        set).
        """
        el = self.elastic
        sol = solve_from(el, TL, start, lambda tr: map_solution(start, self.problem, tr))
        elapsed = sol.solve_time_s
        if not sol.feasible:
            return ElasticAnswer(TL, float("nan"), [], False, sol, None, elapsed,
                                 [f"the elastic problem did not converge ({sol.solver_status})"])
        eps = float(sol.eps)
        tr = el.cache.on_mesh(sol.nodes)
        active = [a for a in tr.active_constraints(sol.w, sol.g, sol.lam_x, sol.lam_g)
                  if not a.startswith(("path deviation", "eps "))]
        on_path = exact(sol) if exact is not None else None
        if on_path is not None:
            return ElasticAnswer(TL, eps, active, True, sol, on_path, elapsed + on_path.solve_time_s,
                                 ["a gait on the path itself, solved from this answer"], exact=True)
        gait = self.verify(TL, sol, VERIFY_FACTOR * eps)
        elapsed += gait.solve_time_s
        ok = checked(gait, self.refinement)
        notes = [] if ok else [f"the check at {VERIFY_FACTOR:g} x eps gave "
                               + ("no gait" if not gait.feasible else "a gait that fails a check")]
        return ElasticAnswer(TL, eps, active, ok, sol, gait, elapsed, notes)

    def verify(self, TL: float, el: GaitSolution, tol: float) -> GaitSolution:
        """The gait problem at ``TL`` (m) with ``--ps-tolerance tol`` (m), started from the elastic answer
        ``el`` (refined, checked)."""
        cs = self.check
        cs.band = (BAND, -tol, tol)
        try:
            tr = cs.cache.on_mesh(el.nodes)
            sol = cs.solve_refined(tr, TL, map_solution(el, self.elastic.problem, tr))
        finally:
            cs.band = None
        sol.eps = tol
        return sol


def solve_from(solver: GaitSolver, TL: float, start: GaitSolution | None,
               decision: Callable[[object], np.ndarray]) -> GaitSolution:
    """``solver``'s problem at ``TL`` (m) started from ``start`` on its mesh (``decision(tr)``: its
    decision vector on the transcription ``tr``), else, where there is none or it does not
    converge, cold; the solve times add up."""
    sol = None
    if start is not None:
        tr = solver.cache.on_mesh(start.nodes)
        sol = solver.solve_on(tr, TL, "refine", decision(tr))
    return or_else(sol, lambda: solver.solve_cold(TL))


def map_solution(sol: GaitSolution, problem: GaitProblem, tr) -> np.ndarray:
    """Decision vector of ``tr`` (on the same mesh size) from the solution ``sol`` of ``problem``, which may be
    another formulation: full states and inputs at the points, t_f, the extras by name (``eps``
    from the solution's largest deviation from the path)."""
    target = tr.problem
    K, n_pts = target.K, tr.n_points
    if sol.x.shape[0] != K * n_pts:
        raise ValueError("the solution is on another mesh size")
    X = target.reduce_state(sol.x).reshape(K, n_pts, -1)
    U = sol.u[:, : target.nu].reshape(K, n_pts, -1)
    values = {"eps": float(np.abs(sol.x[:, target.model.rail_index] - sol.d_des).max())}
    names = [ex.name for ex in problem.extras]
    if names and sol.w is not None:
        values.update({n: float(v) for n, v in zip(names, sol.w[-len(names):])})
    e = tr.extras_guess()
    for i, ex in enumerate(target.extras):
        if ex.name in values and np.isfinite(values[ex.name]):
            e[i] = values[ex.name]
    A = sol.qdd[:, (target.legs if target.exact else list(range(target.nq)))].reshape(K, n_pts, -1)
    return np.clip(tr.pack(X, U, sol.t_f, e, A), tr.lbx, tr.ubx)
