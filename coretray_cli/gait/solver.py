"""Solve the gait NLP for one step length, refine its mesh, and check the answer.

* :class:`GaitSolver` keeps the problem's NLPs and Ipopt instances
  (:class:`~coretray_cli.gait.nlp_cache.NLPCache`) and solves any TL cold (from the
  paper's guess, from several phases of the ball when the phase is free) or warm (from a
  neighbour's primal and dual solution);
* :meth:`GaitSolver.solve` returns a :class:`GaitSolution` with Ipopt's status, the
  maximum constraint violation, the ``local_defect`` (each interval re-integrated from its
  own node to the next by DEFECT_SUBSTEPS Runge-Kutta steps) and the strike and swing checks;
* with a :class:`~coretray_cli.gait.refine.MeshRefinement`, a feasible answer whose
  ``local_defect`` exceeds the tolerance is solved again on a refined mesh (split where
  the defect is), warm-started from itself interpolated onto it, until the tolerance
  or a cap is met.
"""

from __future__ import annotations

import time
from typing import Callable
from dataclasses import dataclass, field

import numpy as np

from coretray_cli.gait.checks import StrikeCheck, SwingCheck, swing_check
from coretray_cli.gait.collocation import DEFAULT_INTERVALS, HermiteSimpson, Transcription
from coretray_cli.gait.nlp_cache import NLPCache
from coretray_cli.gait.problem import GaitProblem
from coretray_cli.gait.refine import MeshRefinement, refine_mesh

#: Ipopt statuses that count as converged.
CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
#: Largest constraint violation of a feasible answer (SI units of each constraint).
FEASIBILITY_TOL = 1e-6
#: Phases of the ball at the strike (s_0) tried by a cold start when the phase is free: the
#: NLP is not convex in s_0, and four starts a quarter cycle apart find the basins.
COLD_PHASES = (0.0, 0.25, 0.5, 0.75)
#: Meshes (intervals) of a cold start's continuation: a cold solve on 8 intervals takes tens of
#: iterations where one on 64 takes hundreds (single-swing gaits on the sample PS: 25-345 against
#: 350-680), and each finer mesh then starts from the coarser answer (10-30 iterations).
COARSE_MESHES = (8, 16)


@dataclass
class GaitSolution:
    """One solved (or failed) step length over one cycle of ``K`` steps.

    Arrays are at the collocation points of every step, step after step (``step`` says
    which; ``time`` runs on over the cycle).
    """

    TL: float
    feasible: bool
    solver_status: str
    iterations: int
    solve_time_s: float
    t_f: float
    objective: float
    max_constraint_violation: float
    local_defect: float
    time: np.ndarray
    x: np.ndarray            # (P, 2 nq): [q, qd] (rad, m; rad/s, m/s)
    u: np.ndarray            # (P, nu): hip torque(s) (N m), rail force u2 (N)
    grf: np.ndarray          # (P, 2): F_T, F_N (N)
    qdd: np.ndarray          # (P, nq): accelerations (rad/s^2, m/s^2)
    support_moment: np.ndarray   # (P,): level rail's external couple (N m), 0 otherwise
    d_des: np.ndarray        # (P,): the path's d_t = offset + PS (m)
    step: np.ndarray         # (P,): step index within the cycle
    strikes: list            # StrikeCheck per step
    swings: list             # SwingCheck per step
    s_0: float = float("nan")        # ball's phase at the first strike (in [0, 1))
    offset: float = float("nan")     # mount offset (m)
    eps: float = float("nan")        # elastic deviation bound (m)
    time_scale: float = float("nan")
    warm_from: float | None = None
    via: list = field(default_factory=list)                  # stepping-stone TLs (m) of a continuation
    nodes: np.ndarray = field(default=None, repr=False)       # mesh node phases s_0..s_N
    refinement_rounds: int = 0
    defect_history: list = field(default_factory=list)       # local_defect of each mesh tried
    start: "GaitSolution | None" = field(default=None, repr=False)   # the answer on the starting mesh
    w: np.ndarray = field(default=None, repr=False)
    g: np.ndarray = field(default=None, repr=False)
    lam_x: np.ndarray = field(default=None, repr=False)
    lam_g: np.ndarray = field(default=None, repr=False)

    @property
    def n_intervals(self) -> int:
        """Intervals of the mesh the answer is on."""
        return int(len(self.nodes) - 1)

    @property
    def starting(self) -> "GaitSolution":
        """The answer on the starting mesh: ``start`` if this one was refined, else itself (what
        a neighbour's warm start takes)."""
        return self.start if self.start is not None else self

    @property
    def strike(self) -> StrikeCheck:
        """The first step's heel strike."""
        return self.strikes[0]

    @property
    def swing(self) -> SwingCheck:
        """The first step's swing."""
        return self.swings[0]

    @property
    def strikes_valid(self) -> bool:
        return bool(self.feasible and all(s.valid for s in self.strikes))

    @property
    def swing_valid(self) -> bool:
        return bool(self.feasible and all(s.valid for s in self.swings))

    @property
    def physically_valid(self) -> bool:
        """Feasible, with valid heel strikes and a single forward swing in every step."""
        return self.strikes_valid and self.swing_valid

    def step_samples(self, k: int) -> np.ndarray:
        """Index of the samples of step ``k``."""
        return np.flatnonzero(self.step == k)

    def support_peak(self) -> float:
        """Largest |support moment| (N m)."""
        return float(np.abs(self.support_moment).max())

    def support_impulse(self) -> float:
        """``int |tau_s| dt`` over the cycle (N m s), by Simpson's rule on each step's points."""
        total = 0.0
        for k in range(int(self.step.max()) + 1):
            i = self.step_samples(k)
            t, v = self.time[i], np.abs(self.support_moment[i])
            total += float(np.sum((t[2::2] - t[0:-1:2]) / 6 * (v[0:-1:2] + 4 * v[1::2] + v[2::2])))
        return total


def _phase_mod(s0: float) -> float:
    return float(s0 % 1.0) if np.isfinite(s0) else s0


class GaitSolver:
    """Solves ``problem`` for any TL, cold or warm, on ``n_intervals`` (or the mesh of ``method``, a
    :class:`~coretray_cli.gait.collocation.HermiteSimpson`), with optional mesh refinement.

    ``refinement`` (None: off) re-solves a feasible answer on refined meshes until its
    ``local_defect`` meets the tolerance (module docstring).
    """

    def __init__(self, problem: GaitProblem, n_intervals: int = DEFAULT_INTERVALS, method=None,
                 refinement: MeshRefinement | None = None):
        self.problem = problem
        #: ``(row name, lo, hi)``: path-constraint bounds applied to every solve (e.g. the PS
        #: tolerance band of an elastic answer's check), None for the problem's own
        self.band: tuple[str, float, float] | None = None
        #: a function of a transcription returning it with other bounds (bounds are solve-time data),
        #: applied to every solve like ``band`` (e.g. the coupled walker's motor limits of an elastic check)
        self.adjust = None
        self.method = method or HermiteSimpson(n_intervals)
        self.refinement = refinement
        self.cache = NLPCache(problem, self.method)
        self.tr = self.cache.transcription(self.method.n_intervals)

    @property
    def build_time_s(self) -> float:
        return self.cache.build_time_s

    @property
    def n_intervals(self) -> int:
        return self.tr.n_intervals

    @property
    def sizes_built(self) -> list[int]:
        return self.cache.sizes

    def solve(self, TL: float, warm_from: GaitSolution | None = None, *, checks: bool = True,
              restart: bool = True, direct: bool = True) -> GaitSolution:
        """Solve for step length ``TL`` (m), from a cold guess or the neighbour's solution ``warm_from``.

        Both start on the starting mesh: a warm start takes the neighbour's primal and dual
        solution there (before its refinement). With ``refinement`` (and ``checks``) a
        feasible answer above the defect tolerance is then refined (:meth:`refine`); the
        starting-mesh answer stays in ``start`` for the next neighbour. ``restart``: allow a
        failed warm start its third try (:meth:`solve_warm`); ``direct``: allow a cold start its
        fallback on the solver's own mesh (:meth:`solve_cold`).
        """
        if warm_from is not None:
            warm_from = warm_from.starting
        if warm_from is not None and warm_from.w is not None:
            sol = self.solve_warm(TL, warm_from, checks=checks, restart=restart)
        else:
            sol = self.solve_cold(TL, checks=checks, direct=direct)
        return self.refined(sol) if checks else sol

    def refined(self, sol: GaitSolution) -> GaitSolution:
        """``sol`` refined (:meth:`refine`) if the solver refines, the starting-mesh answer kept in its
        ``start`` for the next neighbour."""
        if self.refinement is None or not self.refinement.enabled:
            return sol
        start = sol
        sol = self.refine(sol)
        if sol is not start:
            sol.start = start
        return sol

    def solve_warm(self, TL: float, warm_from: GaitSolution, *, checks: bool = True,
                   restart: bool = True) -> GaitSolution:
        """A warm start at ``TL`` (m) from ``warm_from`` on its mesh (no refinement; ``checks``: compute
        the local defect): its primal and dual answer with
        a small barrier, adaptive then monotone; then (``restart``) its primal point with the barrier
        started afresh."""
        tr = self.cache.on_mesh(warm_from.nodes)
        sol = self.solve_warm_on(tr, TL, warm_from.w, warm_from.lam_x, warm_from.lam_g, checks=checks)
        if restart:                   # far from the neighbour: its primal point, a fresh barrier
            sol = or_else(sol, lambda: self.solve_on(tr, TL, "restart", warm_from.w, checks=checks), iterations=True)
        sol.warm_from = warm_from.TL
        return sol

    def solve_warm_on(self, tr: Transcription, TL: float, x0, lam_x, lam_g, *, checks: bool = True) -> GaitSolution:
        """A warm start at ``TL`` (m) on ``tr``'s mesh from the decision vector ``x0`` and the multipliers
        ``lam_x``, ``lam_g``: mode "fast", then, if that fails (the start's active set did not carry
        over), the safe "warm"; the iterations and time of both (``checks``: compute the local defect)."""
        sol = self.solve_on(tr, TL, "fast", x0, lam_x, lam_g, checks=checks)
        return or_else(sol, lambda: self.solve_on(tr, TL, "warm", x0, lam_x, lam_g, checks=checks), iterations=True)

    def solve_cold(self, TL: float, *, checks: bool = True, guess: dict | None = None,
                   direct: bool = True) -> GaitSolution:
        """From a straight-line guess, by mesh continuation.

        Every start (the mirrored postures of ``TL``, then the paper's x(0), x(t_f); with a free
        phase each from every phase of :data:`COLD_PHASES`) is solved on :data:`COARSE_MESHES`'
        first mesh, where a cold solve takes tens of iterations instead of hundreds; the best
        answer that passes the strike and swing checks is carried through the finer meshes to
        the solver's own, each solve starting from the last interpolated. Where that fails (an
        unstable torso is not resolved by the coarse meshes), the solver's own mesh is solved
        from the best coarse answer and from the mirrored guess at its phase (``direct``; these
        solves take hundreds of iterations on the fine mesh where they fail).
        """
        phases = COLD_PHASES if self.problem.extra_index("s_0") is not None else (None,)
        starts = [(kind, s0) for kind in (TL, None) for s0 in phases]
        meshes = [n for n in COARSE_MESHES if n < self.tr.n_intervals] + [self.tr.n_intervals]
        tally = [0, 0.0]

        def run(tr, kind, s0, chk):
            start = dict(guess or {})
            if s0 is not None:
                start.setdefault("s_0", s0)
            sol = self.solve_on(tr, TL, "cold", tr.initial_guess(start, kind), checks=chk)
            tally[0] += sol.iterations
            tally[1] += sol.solve_time_s
            return sol

        best = None
        if len(meshes) > 1:
            coarse = self.cache.transcription(meshes[0])
            for kind, s0 in starts:
                sol = run(coarse, kind, s0, False)
                if best is None or better_answer(sol, best):
                    best = sol
                if kind is None and best.physically_valid:
                    break
            for n in meshes[1:] if best.physically_valid else []:
                tr = self.cache.transcription(n)
                nxt = self.solve_on(tr, TL, "refine", self.cache.on_mesh(best.nodes).interpolate(best.w, tr),
                                    checks=checks and n == meshes[-1])
                tally[0] += nxt.iterations
                tally[1] += nxt.solve_time_s
                best = nxt
                if not nxt.physically_valid:
                    break
        if best is None or (direct and (not best.physically_valid or best.n_intervals != self.tr.n_intervals)):
            # on the solver's own mesh: from the best coarse answer, then from the guess at its phase
            tries = []
            if best is not None:
                tr0 = self.cache.on_mesh(best.nodes)
                tries.append(self.solve_on(self.tr, TL, "cold", tr0.interpolate(best.w, self.tr), checks=checks))
                tally[0] += tries[-1].iterations
                tally[1] += tries[-1].solve_time_s
            if not (tries and tries[-1].physically_valid):
                s0 = best.s_0 if best is not None and np.isfinite(best.s_0) else (None if phases == (None,) else 0.0)
                tries.append(run(self.tr, TL, s0, checks))
            best = tries[0]
            for sol in tries[1:]:
                if better_answer(sol, best):
                    best = sol
        best.iterations, best.solve_time_s = tally
        return best

    def solve_refined(self, tr: Transcription, TL: float, x0) -> GaitSolution:
        """One solve at ``TL`` (m) on ``tr``'s mesh from the decision vector ``x0`` (mode "refine": a start
        close to the answer), then, if it converged and the solver refines, :meth:`refine`."""
        sol = self.solve_on(tr, TL, "refine", x0)
        if sol.feasible and self.refinement is not None and self.refinement.enabled:
            sol = self.refine(sol)
        return sol

    def refine(self, sol: GaitSolution) -> GaitSolution:
        """Re-solve ``sol`` on refined meshes while it is feasible and above the defect tolerance.

        Each round splits the intervals by :func:`~coretray_cli.gait.refine.refine_mesh` and
        starts from the previous answer interpolated onto the new mesh. Returns the last
        feasible answer (a failed round keeps the one before), with the rounds, the defect of
        every mesh tried and the total iterations and time.
        """
        ref = self.refinement
        best = sol
        iters, elapsed, history = sol.iterations, sol.solve_time_s, [sol.local_defect]
        rounds = 0
        while (best.feasible and best.local_defect > ref.tol and rounds < ref.max_rounds
               and best.n_intervals < ref.max_intervals):
            tr = self.cache.on_mesh(best.nodes)
            nodes = refine_mesh(tr.nodes, tr.interval_defects(best.w), ref.tol, max_intervals=ref.max_intervals,
                                multiple=ref.multiple, safety=ref.safety, order=tr.error_order)
            if len(nodes) == len(tr.nodes):
                break
            new = self.cache.on_mesh(nodes)
            nxt = self.solve_on(new, best.TL, "refine", tr.interpolate(best.w, new))
            rounds += 1
            iters += nxt.iterations
            elapsed += nxt.solve_time_s
            history.append(nxt.local_defect)
            if not nxt.feasible:
                break
            nxt.warm_from, nxt.via = best.warm_from, best.via
            best = nxt
        best.iterations, best.solve_time_s = iters, elapsed
        best.refinement_rounds, best.defect_history = rounds, history
        return best

    def solve_on(self, tr: Transcription, TL: float, mode: str, x0, lam_x=None, lam_g=None, *,
                 checks: bool = True) -> GaitSolution:
        """One Ipopt solve at ``TL`` (m) on ``tr``'s mesh in ``mode`` ("cold", "fast", "warm", "restart",
        "refine") from ``x0`` (with the multipliers ``lam_x``, ``lam_g`` for "fast" and "warm"),
        unpacked and checked (:func:`unpack_solution`; ``checks``: compute the local defect)."""
        solver = self.cache.solver(tr.n_intervals, mode)
        if self.band is not None:
            tr = tr.with_band(*self.band)
        if self.adjust is not None:
            tr = self.adjust(tr)
        args = dict(p=tr.params(TL), lbx=tr.lbx, ubx=tr.ubx, lbg=tr.lbg, ubg=tr.ubg, x0=x0)
        if mode in ("warm", "fast"):
            args.update(lam_x0=lam_x, lam_g0=lam_g)
        t0 = time.perf_counter()
        sol = solver(**args)
        elapsed = time.perf_counter() - t0
        st = solver.stats()
        return unpack_solution(tr, TL, sol, str(st["return_status"]), int(st["iter_count"]), elapsed,
                               checks=checks)


def or_else(sol: GaitSolution | None, other: Callable[[], GaitSolution], *,
            iterations: bool = False) -> GaitSolution:
    """``sol`` if it is feasible, else ``other()`` with ``sol``'s solve time added to its own (and its
    iterations, with ``iterations``)."""
    if sol is not None and sol.feasible:
        return sol
    alt = other()
    if sol is not None:
        alt.solve_time_s += sol.solve_time_s
        if iterations:
            alt.iterations += sol.iterations
    return alt


def unpack_solution(tr: Transcription, TL: float, sol: dict, status: str, iterations: int, elapsed: float,
                    *, checks: bool = True) -> GaitSolution:
    """A :class:`GaitSolution` for ``TL`` (m) from Ipopt's answer ``sol`` on ``tr`` (its ``status``,
    ``iterations`` and ``elapsed`` time, s): full state and inputs at every point, ground force,
    support moment, strike and swing checks, and (``checks``) the local defect."""
    prob = tr.problem
    w = np.asarray(sol["x"]).ravel()
    g = np.asarray(sol["g"]).ravel()
    viol = tr.violation(w, g)
    feasible = status in CONVERGED and viol <= FEASIBILITY_TOL
    Xs, Us, As, tf, e = tr.unpack(w)
    phase = tr.phase
    full = prob.functions["full"].map(tr.n_points)
    foot_f = prob.functions["foot"].map(tr.n_points)
    parts = {k: [] for k in ("x", "u", "grf", "support", "d", "t", "step", "qdd")}
    strikes, swings = [], []
    mu = prob.cfg.mu
    for k in range(tr.K):
        X, U, A = Xs[k], Us[k], As[k]
        xf, uf, grf, sup, dd, qdd = (np.asarray(v).T for v in full(X.T, U.T, A.T, phase[None, :], tf, e, k))
        parts["qdd"].append(qdd)
        parts["x"].append(xf)
        parts["u"].append(uf)
        parts["grf"].append(grf)
        parts["support"].append(sup.ravel())
        parts["d"].append(dd.ravel())
        parts["t"].append((k + phase) * tf)
        parts["step"].append(np.full(tr.n_points, k))
        _, strike = prob.boundary(Xs[(k + 1) % tr.K][0], X[-1], tf, TL, e, k)
        sv = np.asarray(strike).ravel()
        strikes.append(StrikeCheck(descent_speed=float(sv[0]), normal_impulse=float(sv[1]),
                                   tangential_impulse=float((sv[3] - sv[2]) / 2.0), liftoff_speed=float(sv[4]),
                                   mu=mu))
        foot = np.asarray(foot_f(X.T, U.T, A.T, phase[None, :], tf, e, k)).T
        swings.append(swing_check(foot[:, 0], foot[:, 2]))
    defect = tr.local_defect(w) if checks else float("nan")
    s0 = prob.phase_offset(e)
    return GaitSolution(
        TL=float(TL), feasible=bool(feasible), solver_status=status, iterations=iterations, solve_time_s=elapsed,
        t_f=tf, objective=float(sol["f"]), max_constraint_violation=viol, local_defect=defect,
        time=np.concatenate(parts["t"]), x=np.vstack(parts["x"]), u=np.vstack(parts["u"]),
        grf=np.vstack(parts["grf"]), qdd=np.vstack(parts["qdd"]), support_moment=np.concatenate(parts["support"]),
        d_des=np.concatenate(parts["d"]), step=np.concatenate(parts["step"]), strikes=strikes, swings=swings,
        s_0=_phase_mod(float(s0)) if prob.ps is not None else float("nan"),
        offset=float(prob.mount_offset(e)),
        eps=float(e[prob.extra_index("eps")]) if prob.elastic else float("nan"),
        time_scale=float(prob.time_scale(tf)), nodes=tr.nodes.copy(),
        defect_history=[defect] if checks else [], w=w, g=g,
        lam_x=np.asarray(sol["lam_x"]).ravel(), lam_g=np.asarray(sol["lam_g"]).ravel())


def better_answer(new: GaitSolution, old: GaitSolution) -> bool:
    """True if ``new`` is the better of two answers to one TL: feasible where ``old`` is not,
    physically valid where ``old`` is not, else lower in objective."""
    if new.feasible != old.feasible:
        return new.feasible
    if new.physically_valid != old.physically_valid:
        return new.physically_valid
    if not new.feasible:
        return new.max_constraint_violation < old.max_constraint_violation
    return new.objective < old.objective
