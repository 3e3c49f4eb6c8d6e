"""The sweep over step lengths: warm starts, continuation, a second pass and the elastic answers.

:func:`sweep` walks a list of TL outwards from :data:`SWEEP_START`, each warm-started
(primal and dual) from its neighbour's solution on the starting mesh (before the
neighbour's refinement), moved along the secant of the last two answers, then refined
on its own. A warm start that fails is followed by a
cold start at that TL, then by stepping-stone TLs halfway to the neighbour (:func:`reach`). A second pass
(:func:`improve`) carries a better local answer across the sweep: the NLP is not convex,
and a one-way sweep keeps whichever basin the cold start fell into. Last, every TL
without a gait that passes every check gets its elastic answer
(:mod:`coretray_cli.gait.elastic`), started from its nearest neighbour with a gait.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Callable, Sequence

import numpy as np

from coretray_cli.gait.defaults import IMPROVE_MARGIN, IMPROVE_TRIGGER, SWEEP_START
from coretray_cli.gait.elastic import ElasticAnswer, ElasticSolver, checked, map_solution
from coretray_cli.gait.solver import GaitSolution, GaitSolver

#: Halvings of the TL step a failed warm start may try (:func:`reach`), and the smallest step
#: (m) worth halving.
CONTINUATION_DEPTH = 2
MIN_CONTINUATION_STEP = 1e-3
#: Ipopt's status when its restoration phase ends at a point of least constraint violation
#: that is not feasible: from a neighbour's gait, the family of gaits folds before the TL.
LOCALLY_INFEASIBLE = "Infeasible_Problem_Detected"
#: Largest ratio of the step ahead to the step behind for which a warm start is extrapolated
#: along the secant of the last two answers (:func:`secant_start`).
SECANT_MAX_RATIO = 2.0
#: An elastic answer below this deviation (m) is tried once more on the path itself, from itself:
#: a direct solve can fail where a gait exists (the torso's stride at TL = 0.3 m: the elastic
#: answer needed 0.2 micrometres).
EXACT_FROM_ELASTIC = 1e-3
# The second pass (IMPROVE_TRIGGER, IMPROVE_MARGIN in gait.defaults): from one family of local
# answers to another the objective changes by tens of %, along a family by a few % per 0.05 m.


@dataclass
class SweepResult:
    """The answers of a sweep: the gait per TL, the elastic answers, and how they were found."""

    solutions: list
    order: list
    improved: list = field(default_factory=list)
    improve_time_s: float = 0.0
    elastic: dict = field(default_factory=dict)        # TL -> ElasticAnswer
    elastic_time_s: float = 0.0
    elastic_build_time_s: float = 0.0


def sweep_order(tls: Sequence[float], start: float | None = SWEEP_START) -> list[float]:
    """The order in which a sweep visits ``tls``: from the one nearest ``start`` up, then down."""
    vals = sorted({round(float(t), 12) for t in tls})
    if not vals:
        raise ValueError("no step lengths")
    s = vals[0] if start is None else min(vals, key=lambda t: (abs(t - start), t))
    up = [t for t in vals if t > s]
    down = [t for t in vals if t < s][::-1]
    return [s] + up + down


def sweep(solver: GaitSolver, tls: Sequence[float], *, warm: bool = True, start: float | None = SWEEP_START,
          checks: bool = True, second_pass: bool = True, elastic: bool = True,
          progress: Callable[[int], None] | None = None) -> SweepResult:
    """Solve every TL of ``tls`` (m) with ``solver``; the solutions in ascending TL, with the elastic
    answers of those without a gait.

    With ``warm``, the TL nearest ``start`` is solved cold, then the sweep goes up and
    then down from it, each TL warm-started from the last feasible neighbour on its way.
    ``checks``: local defects and refinement; ``second_pass``: :func:`improve`; ``elastic``: the
    elastic answers. ``progress(n)`` is called as TLs are done.
    """
    order = sweep_order(tls, start)
    done: dict[float, GaitSolution] = {}
    first = order[0]
    for tl in order:
        neighbour = behind = None
        if warm and tl != first:
            chain = [t for t in order[: order.index(tl)] if (t - first) * (tl - first) > 0 or t == first]
            # the nearest feasible TLs on the way from the start (else the nearest tried)
            feas = sorted((t for t in chain if done[t].feasible), key=lambda t: abs(t - tl))
            pick = feas or sorted(chain, key=lambda t: abs(t - tl))
            neighbour = done[pick[0]] if pick else None
            behind = done[feas[1]] if len(feas) > 1 and pick[0] == feas[0] else None
        done[tl] = reach(solver, tl, neighbour, checks=checks, behind=behind)
        if progress:
            progress(1)
    res = SweepResult([], order)
    if warm and second_pass:
        t0 = time.perf_counter()
        res.improved = improve(solver, done, checks=checks)
        res.improve_time_s = time.perf_counter() - t0
    # a problem without a pelvis path may bring its own elastic answer (the coupled walker's)
    own = getattr(solver.problem, "elastic_solver", None)
    if elastic and (solver.problem.ps is not None or own is not None):
        missing = [t for t in sorted(done) if not checked(done[t], solver.refinement)]
        if missing:
            t0 = time.perf_counter()
            es = own(solver.method, solver.refinement) if own is not None else \
                ElasticSolver(solver.problem, solver.method, solver.refinement)
            for tl in missing:
                exact = None if own is not None else (lambda el, tl=tl: exact_from_elastic(solver, es, el, tl))
                ans = elastic_answer(es, tl, done, exact)
                if ans.exact:
                    done[tl] = ans.gait
                else:
                    res.elastic[tl] = ans
            res.elastic_time_s = time.perf_counter() - t0
            res.elastic_build_time_s = es.build_time_s
    res.solutions = [done[t] for t in sorted(done)]
    return res


def secant_start(a: GaitSolution, b: GaitSolution, TL: float) -> GaitSolution:
    """A warm start for ``TL`` (m) from the neighbour ``a``, moved along the secant through ``b`` (the TL
    before ``a``): its starting-mesh answer, primal and dual, extrapolated linearly in TL.

    A continuation's predictor: where the gaits change smoothly with TL the corrector then
    starts a step closer (on the compass sweep 3-4 Ipopt iterations instead of 5). Only
    between answers on one mesh, with ``b`` behind ``a`` and not more than
    :data:`SECANT_MAX_RATIO` of a step further back than ``TL`` is ahead; else ``a``. The start
    keeps ``a``'s TL (the neighbour a warm start reports and halves towards).
    """
    sa, sb = a.starting, b.starting
    if not (sa.feasible and sb.feasible) or sa.w is None or sb.w is None or sa.nodes is None \
            or sb.nodes is None or not np.array_equal(sa.nodes, sb.nodes):
        return a
    back = sa.TL - sb.TL
    r = (TL - sa.TL) / back if back != 0 else 0.0
    if not 0.0 < r <= SECANT_MAX_RATIO:
        return a
    return replace(sa, w=sa.w + r * (sa.w - sb.w), lam_x=sa.lam_x + r * (sa.lam_x - sb.lam_x),
                   lam_g=sa.lam_g + r * (sa.lam_g - sb.lam_g), start=None)


def elastic_answer(es: ElasticSolver, TL: float, done: dict[float, GaitSolution],
                   exact: Callable[[GaitSolution], GaitSolution | None] | None = None) -> ElasticAnswer:
    """The elastic answer of ``es`` for ``TL``, from its nearest neighbour in ``done`` with a checked gait
    (else its own answer); ``exact`` as in :meth:`ElasticSolver.answer`."""
    good = sorted((t for t, s in done.items() if t != TL and checked(s, es.refinement)), key=lambda t: abs(t - TL))
    starts = [done[good[0]]] if good else []
    starts.append(done[TL])
    best = None
    for st in starts:
        st = st.starting
        ans = es.answer(TL, st, exact)
        if best is None or (ans.found and (not best.found or ans.value < best.value)):
            best = ans
        if best.found and best.verified:
            break
    return best


def exact_from_elastic(solver: GaitSolver, es: ElasticSolver, el: GaitSolution, TL: float) -> GaitSolution | None:
    """A checked gait on the path itself at ``TL`` (m), solved by ``solver`` from the elastic solution ``el``
    (of ``es``) when it needs next to no deviation (``el.eps`` below :data:`EXACT_FROM_ELASTIC`, m): the
    direct solve had failed, not the problem. None otherwise."""
    if not (el.feasible and el.eps < EXACT_FROM_ELASTIC):
        return None
    tr = solver.cache.on_mesh(el.nodes)
    sol = solver.solve_refined(tr, TL, map_solution(el, es.elastic.problem, tr))
    return sol if checked(sol, solver.refinement) else None


def reach(solver: GaitSolver, TL: float, warm_from: GaitSolution | None, *, checks: bool = True,
          depth: int = CONTINUATION_DEPTH, fresh: bool = True,
          behind: GaitSolution | None = None) -> GaitSolution:
    """Solve ``TL`` with ``solver`` warm from the neighbour ``warm_from``; where that fails, start afresh,
    then halve the step in TL (``checks``: local defect and refinement of the answer).

    With ``behind``, the answer before ``warm_from`` on the sweep's way, the warm start is
    extrapolated along their secant (:func:`secant_start`).

    A failed warm start is most often the end of the neighbour's family of gaits (it folds
    back, or meets another): with ``fresh``, ``TL`` is then solved cold on the coarse
    meshes (:meth:`~coretray_cli.gait.solver.GaitSolver.solve_cold` without its slow direct
    fallback) and a gait that passes the strike and swing checks on the solver's mesh is
    taken. Else, unless the warm start ended locally infeasible (:data:`LOCALLY_INFEASIBLE`:
    the family folds between the neighbour and ``TL``, and smaller steps do not pass a fold),
    the TL halfway to the neighbour is reached first and ``TL`` then from there,
    each by :func:`reach` with one halving less (at most ``2^(depth+1) - 1`` warm solves,
    steps not below :data:`MIN_CONTINUATION_STEP`). The intermediate step lengths are only
    stepping stones (solved on the starting mesh, not reported); the answer lists them in
    ``via``. A cold solve is returned as is.
    """
    start = secant_start(warm_from, behind, TL) if warm_from is not None and behind is not None else warm_from
    sol = solver.solve(TL, start, checks=checks, restart=checks)          # stepping stones: two tries
    if sol.feasible or warm_from is None or depth <= 0:
        return sol
    if fresh:
        cold = solver.solve(TL, None, checks=checks, direct=False)
        if cold.physically_valid and cold.n_intervals >= solver.n_intervals:
            return cold
    if sol.solver_status == LOCALLY_INFEASIBLE:
        return sol
    mid = round(0.5 * (TL + warm_from.TL), 12)
    if abs(mid - warm_from.TL) < MIN_CONTINUATION_STEP:
        return sol
    stone = reach(solver, mid, warm_from, checks=False, depth=depth - 1, fresh=False, behind=behind)
    if not stone.feasible:
        return sol
    again = reach(solver, TL, stone, checks=checks, depth=depth - 1, fresh=False, behind=warm_from)
    if not again.feasible:
        return sol
    again.via = stone.via + [mid] + again.via
    return again


def improve(solver: GaitSolver, done: dict[float, GaitSolution], *, checks: bool = True) -> list[float]:
    """Second pass of ``solver`` over a sweep: re-solve a TL from a neighbour that did better (``checks``
    as in :func:`reach`); returns the TLs replaced.

    Up the sorted TLs and then down, a TL is solved again, warm from its neighbour just
    passed, when it has no gait or the neighbour's objective is lower by more than
    :data:`IMPROVE_TRIGGER` (relative). The answer replaces the old one when it is better
    (:func:`better`). ``done`` is updated in place.
    """
    tls = sorted(done)
    replaced: list[float] = []
    for seq in (tls, tls[::-1]):
        for prev, tl in zip(seq, seq[1:]):
            nb, cur = done[prev], done[tl]
            if not nb.feasible:
                continue
            if cur.feasible and not nb.objective < cur.objective - IMPROVE_TRIGGER * abs(cur.objective):
                continue
            cand = solver.solve(tl, nb, checks=checks)
            if better(cand, cur):
                done[tl] = cand
                replaced.append(tl)
    return replaced


def better(new: GaitSolution, old: GaitSolution) -> bool:
    """True if ``new`` is the better answer: feasible where ``old`` is not, physically valid
    where ``old`` is not, or as valid and lower in objective by more than :data:`IMPROVE_MARGIN`."""
    if not new.feasible:
        return False
    if not old.feasible:
        return True
    if new.physically_valid != old.physically_valid:
        return new.physically_valid
    return new.objective < old.objective - IMPROVE_MARGIN * abs(old.objective)
