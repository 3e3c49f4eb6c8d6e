"""Solve the gait NLP for one step length or a sweep, and check the answers.

* :class:`GaitSolver` builds the transcription once (TL is a parameter) and keeps
  a cold and a warm Ipopt instance;
* :meth:`GaitSolver.solve` returns a :class:`GaitSolution` with Ipopt's status,
  the maximum constraint violation, the ``local_defect`` (each interval
  re-integrated at tight tolerance from its own node to the next) and the
  heel-strike checks;
* with a :class:`~coretray_cli.gait.refine.MeshRefinement`, a feasible answer whose
  ``local_defect`` exceeds the tolerance is solved again on a refined mesh (split where
  the defect is), warm-started from itself interpolated onto it, until the tolerance
  or a cap is met; one NLP per number of intervals, built on first use;
* :meth:`GaitSolver.sweep` walks a list of TL outwards from a start value, each
  warm-started (primal and dual) from its neighbour's solution on the starting mesh
  (before the neighbour's refinement), then refined on its own.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Callable, Sequence

import numpy as np
from scipy.integrate import solve_ivp

from coretray_cli.gait.collocation import DEFAULT_INTERVALS, HermiteSimpson, Transcription
from coretray_cli.gait.problem import GaitProblem
from coretray_cli.gait.refine import MeshRefinement, interpolate_solution, refine_mesh

#: Ipopt statuses that count as converged.
CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
#: Largest constraint violation of a feasible answer (SI units of each constraint).
FEASIBILITY_TOL = 1e-6
#: Ipopt options of a re-solve on a refined mesh from an interpolated answer (primal only):
#: a small initial barrier keeps Ipopt near the interpolated point.
REFINE_OPTIONS = {"ipopt.mu_init": 1e-4, "ipopt.bound_push": 1e-6, "ipopt.bound_frac": 1e-6,
                  "ipopt.mu_strategy": "adaptive"}
#: Slack on the strike checks of a returned answer (m/s, N s).
STRIKE_TOL = 1e-7


@dataclass(frozen=True)
class StrikeCheck:
    """The heel strike at t_f (MODEL.md §3).

    ``descent_speed``: swing foot speed into the ground just before (m/s, > 0 valid);
    ``normal_impulse``, ``tangential_impulse``: ground impulse at the striking foot
    (N s); ``friction_ratio`` = |I_T| / I_N; ``liftoff_speed``: trailing foot speed
    away from the ground just after (m/s, > 0 valid).
    """

    descent_speed: float
    normal_impulse: float
    tangential_impulse: float
    liftoff_speed: float
    mu: float

    @property
    def friction_ratio(self) -> float:
        return abs(self.tangential_impulse) / self.normal_impulse if self.normal_impulse > 0 else float("inf")

    @property
    def valid(self) -> bool:
        """Swing foot moving down, normal impulse >= 0 inside the friction cone, trailing foot lifting off."""
        return bool(self.descent_speed > 0.0 and self.normal_impulse >= -STRIKE_TOL
                    and abs(self.tangential_impulse) <= self.mu * self.normal_impulse + STRIKE_TOL
                    and self.liftoff_speed > 0.0)

    def as_attrs(self) -> dict:
        return {"strike_valid": self.valid, "strike_descent_speed": self.descent_speed,
                "strike_normal_impulse": self.normal_impulse,
                "strike_tangential_impulse": self.tangential_impulse,
                "strike_friction_ratio": self.friction_ratio, "strike_liftoff_speed": self.liftoff_speed}


#: Smallest travel (m) of the swing foot that counts as a move forward or back in a swing check.
SWING_TRAVEL_TOL = 0.01


@dataclass(frozen=True)
class SwingCheck:
    """The swing of one step, from the swing foot's path relative to the stance foot.

    ``crossings``: how often the swing foot passes the stance foot (sign changes of its
    position along the ground; 1 for a proper step); ``forward_swings``: how many
    separate forward movements of the foot, each of more than ``SWING_TRAVEL_TOL`` m
    (1 for a proper step; a late retraction, the foot moving back just before the
    strike, is allowed); ``backward_travel``: total backward travel of the foot (m);
    ``min_height``: lowest swing-foot height above the ground between lift-off and
    strike (m; a walker without knees dips below 0 near mid-stance, as every
    compass-gait model does); ``time_below``: fraction of the step with the foot below
    the ground.
    """

    crossings: int
    forward_swings: int
    backward_travel: float
    min_height: float
    time_below: float

    @property
    def valid(self) -> bool:
        """One forward swing that passes the stance foot once."""
        return self.crossings == 1 and self.forward_swings == 1

    def as_attrs(self) -> dict:
        return {"swing_valid": self.valid, "swing_crossings": self.crossings,
                "swing_forward_swings": self.forward_swings, "swing_backward_travel": self.backward_travel,
                "swing_min_height": self.min_height, "swing_time_below": self.time_below}


def swing_check(x_sw: np.ndarray, h_sw: np.ndarray, tol: float = SWING_TRAVEL_TOL) -> SwingCheck:
    """Count crossings and forward swings of a swing-foot path sampled over the step.

    ``x_sw``: position along the ground relative to the stance foot (m), from ``-TL``
    at lift-off to ``+TL`` at the strike; ``h_sw``: height above the ground (m).
    Moves shorter than ``tol`` (m) are not counted as swings.
    """
    x = np.asarray(x_sw, float).ravel()
    h = np.asarray(h_sw, float).ravel()
    sign = np.sign(x)
    sign = sign[sign != 0]
    crossings = int(np.count_nonzero(np.diff(sign)))
    # runs of forward / backward motion, with hysteresis tol: a run ends once the foot has
    # turned back by more than tol from the run's extreme
    runs, direction, extreme = [], 0, x[0]
    for xi in x[1:]:
        if direction == 0:
            if abs(xi - extreme) > tol:
                direction = 1 if xi > extreme else -1
                runs.append(direction)
                extreme = xi
        elif direction * (xi - extreme) > 0:
            extreme = xi
        elif direction * (extreme - xi) > tol:
            direction = -direction
            runs.append(direction)
            extreme = xi
    forward = runs.count(1)
    back = float(np.clip(-np.diff(x), 0.0, None).sum())
    inner = h[1:-1] if h.size > 2 else h
    return SwingCheck(crossings, forward, back, float(inner.min()), float(np.mean(inner < 0.0)))


@dataclass
class GaitSolution:
    """One solved (or failed) step length. Arrays are at the 2N + 1 collocation points."""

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
    x: np.ndarray            # (2N+1, 6): q_st, q_sw, d_t (rad, rad, m), rates
    u: np.ndarray            # (2N+1, 2): u1 (N m), u2 (N)
    grf: np.ndarray          # (2N+1, 2): F_T, F_N (N)
    strike: StrikeCheck
    swing: SwingCheck | None = None
    warm_from: float | None = None
    via: list = field(default_factory=list)                  # stepping-stone TLs (m) of a continuation
    nodes: np.ndarray = field(default=None, repr=False)       # mesh node phases s_0..s_N
    refinement_rounds: int = 0
    defect_history: list = field(default_factory=list)       # local_defect of each mesh tried
    start: "GaitSolution | None" = field(default=None, repr=False)   # the answer on the starting mesh
    w: np.ndarray = field(default=None, repr=False)
    lam_x: np.ndarray = field(default=None, repr=False)
    lam_g: np.ndarray = field(default=None, repr=False)

    @property
    def n_intervals(self) -> int:
        """Intervals of the mesh the answer is on."""
        return int(len(self.nodes) - 1) if self.nodes is not None else (len(self.time) - 1) // 2

    @property
    def physically_valid(self) -> bool:
        """Feasible, with a valid heel strike and a single forward swing."""
        return bool(self.feasible and self.strike.valid and self.swing is not None and self.swing.valid)

    @property
    def summary_row(self) -> dict:
        """One line of the summary; ``strikes_valid`` and ``swing_valid`` only for a feasible gait."""
        return {"TL": self.TL, "feasible": self.feasible, "strikes_valid": self.feasible and self.strike.valid,
                "swing_valid": self.feasible and self.swing is not None and self.swing.valid,
                "t_f": self.t_f, "peak_u1": float(np.abs(self.u[:, 0]).max()),
                "peak_u2": float(np.abs(self.u[:, 1]).max()), "min_FN": float(self.grf[:, 1].min()),
                "iterations": self.iterations, "solve_time_s": self.solve_time_s,
                "n_intervals": self.n_intervals, "local_defect": self.local_defect}


def local_defect(problem: GaitProblem, tr: Transcription, w: np.ndarray, *, rtol: float = 1e-11,
                 atol: float = 1e-12) -> float:
    """Largest state error when each interval is re-integrated from its own node to the next.

    The maximum of :func:`interval_defects` (state units: rad, m, rad/s, m/s).
    """
    return float(np.max(interval_defects(problem, tr, w, rtol=rtol, atol=atol)))


def interval_defects(problem: GaitProblem, tr: Transcription, w: np.ndarray, *, rtol: float = 1e-11,
                     atol: float = 1e-12) -> np.ndarray:
    """Per interval (N,), the largest state error when it is re-integrated from its node to the next.

    The inputs follow the transcription's quadratic through the interval's node,
    midpoint and end values; d_t follows PS exactly (or is a state). All N
    intervals are integrated together, as one system in the interval's local time
    ``tau in [0, 1]``, by DOP853 at tight tolerance (``rtol``, ``atol``). Units are
    those of the states (rad, m, rad/s, m/s). Replaying u(t) over the whole step from
    x(0) is no measure of accuracy: the open-loop gait is unstable.
    """
    X, U, tf = tr.unpack(w)
    N = tr.n_intervals
    nx = problem.nx
    f = problem.functions["f"].map(N)
    xa, xb = X[0:-1:2].T, X[2::2].T
    ua, um, ub = U[0:-1:2].T, U[1::2].T, U[2::2].T
    s0 = tr.nodes[:-1]
    ds = np.diff(tr.nodes)
    h = tf * ds

    def rhs(tau, y):
        L0, L1, L2 = 2 * (tau - 0.5) * (tau - 1), -4 * tau * (tau - 1), 2 * tau * (tau - 0.5)
        uv = L0 * ua + L1 * um + L2 * ub
        xv = y.reshape(nx, N)
        return (h[None, :] * np.asarray(f(xv, uv, (s0 + tau * ds)[None, :], tf))).ravel()

    sol = solve_ivp(rhs, (0.0, 1.0), xa.ravel(), method="DOP853", rtol=rtol, atol=atol)
    if not sol.success:
        return np.full(N, np.inf)
    return np.abs(sol.y[:, -1].reshape(nx, N) - xb).max(axis=0)


#: Halvings of the TL step a failed warm start may try (:meth:`GaitSolver.reach`), and the
#: smallest step (m) worth halving.
CONTINUATION_DEPTH = 2
MIN_CONTINUATION_STEP = 1e-3

#: The second pass re-solves a TL from a neighbour whose objective is lower by more than
#: IMPROVE_TRIGGER (relative; from one family of local answers to another the step time
#: halves, along a family it changes by a few % per 0.05 m), and keeps the new answer if it
#: is lower by more than IMPROVE_MARGIN.
IMPROVE_TRIGGER = 0.2
IMPROVE_MARGIN = 0.01


class GaitSolver:
    """The NLP of a problem, one per number of intervals; solves any TL, cold or warm.

    ``refinement`` (None: off) re-solves a feasible answer on refined meshes until its
    ``local_defect`` meets the tolerance (module docstring).
    """

    def __init__(self, problem: GaitProblem, n_intervals: int = DEFAULT_INTERVALS, method=None,
                 refinement: MeshRefinement | None = None):
        self.problem = problem
        self.method = method or HermiteSimpson(n_intervals)
        self.refinement = refinement
        self.build_time_s = 0.0
        self.improved: list[float] = []
        self.improve_time_s = 0.0
        self._nlps: dict[int, Transcription] = {}
        self._solvers: dict[tuple[int, str], object] = {}
        self._derivatives: dict[int, dict] = {}
        t0 = time.perf_counter()
        self.tr = self.method.transcribe(problem)
        self.build_time_s = time.perf_counter() - t0
        self._nlps[self.tr.n_intervals] = self.tr
        self._solver(self.tr.n_intervals, "cold")
        self._solver(self.tr.n_intervals, "warm")
        self._solver(self.tr.n_intervals, "fast")

    def _solver(self, N: int, mode: str):
        """Ipopt instance of the size-N NLP for ``mode`` (cold, fast, warm, refine), built on first use.

        The derivatives (exact Hessian of the Lagrangian, constraint Jacobian, gradient) are
        generated once per size and shared by its instances.
        """
        key = (N, mode)
        if key not in self._solvers:
            t0 = time.perf_counter()
            extra = {"refine": REFINE_OPTIONS}.get(mode, {})
            derivs = self._derivatives.get(N)
            solver = self._nlps[N].solver(warm=mode in ("warm", "fast"), fast=mode == "fast",
                                          extra={**extra, **(derivs or {})})
            if derivs is None:
                self._derivatives[N] = {k: solver.get_function(n) for k, n in (
                    ("hess_lag", "nlp_hess_l"), ("jac_g", "nlp_jac_g"), ("grad_f", "nlp_grad_f"))}
            self._solvers[key] = solver
            self.build_time_s += time.perf_counter() - t0
        return self._solvers[key]

    def on_mesh(self, nodes: np.ndarray) -> Transcription:
        """The transcription on node phases ``nodes`` (the NLP of that size is built once)."""
        N = len(nodes) - 1
        if N not in self._nlps:
            t0 = time.perf_counter()
            self._nlps[N] = replace(self.method, n_intervals=N).transcribe(self.problem)
            self.build_time_s += time.perf_counter() - t0
        return self._nlps[N].on_mesh(nodes)

    @property
    def n_intervals(self) -> int:
        return self.tr.n_intervals

    @property
    def sizes_built(self) -> list[int]:
        """Numbers of intervals whose NLP has been built."""
        return sorted(self._nlps)

    def solve(self, TL: float, warm_from: GaitSolution | None = None, *, checks: bool = True) -> GaitSolution:
        """Solve for step length ``TL`` (m), from the paper's guess or a neighbour's solution.

        Both start on the starting mesh: a warm start takes the neighbour's primal and dual
        solution there (before its refinement). With ``refinement`` (and ``checks``) a
        feasible answer above the defect tolerance is then refined (:meth:`refine`); the
        starting-mesh answer stays in ``start`` for the next neighbour.
        """
        if warm_from is not None and warm_from.start is not None:
            warm_from = warm_from.start
        if warm_from is not None and warm_from.w is not None:
            tr = self.on_mesh(warm_from.nodes) if warm_from.nodes is not None else self.tr
            args = (warm_from.w, warm_from.lam_x, warm_from.lam_g)
            sol = self._solve_on(tr, TL, "fast", *args, checks)
            if not sol.feasible:          # the neighbour's active set did not carry over: the safe try
                first = sol
                sol = self._solve_on(tr, TL, "warm", *args, checks)
                sol.iterations += first.iterations
                sol.solve_time_s += first.solve_time_s
            sol.warm_from = warm_from.TL
        else:
            sol = self._solve_on(self.tr, TL, "cold", self.tr.initial_guess(), None, None, checks)
        if checks and self.refinement is not None and self.refinement.enabled:
            start = sol
            sol = self.refine(sol)
            if sol is not start:
                sol.start = start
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
            tr = self.on_mesh(best.nodes)
            d = interval_defects(self.problem, tr, best.w)
            nodes = refine_mesh(tr.nodes, d, ref.tol, max_intervals=ref.max_intervals, multiple=ref.multiple,
                                safety=ref.safety)
            if len(nodes) == len(tr.nodes):
                break
            new = self.on_mesh(nodes)
            w0 = interpolate_solution(tr, best.w, new)
            nxt = self._solve_on(new, best.TL, "refine", w0, None, None, True)
            rounds += 1
            iters += nxt.iterations
            elapsed += nxt.solve_time_s
            history.append(nxt.local_defect)
            if not nxt.feasible:
                break
            nxt.warm_from = best.warm_from
            best = nxt
        best.iterations, best.solve_time_s = iters, elapsed
        best.refinement_rounds, best.defect_history = rounds, history
        return best

    def _solve_on(self, tr: Transcription, TL: float, mode: str, x0, lam_x, lam_g, checks: bool) -> GaitSolution:
        """One Ipopt solve on ``tr``'s mesh: mode "cold", "fast" or "warm" (primal and dual; the two
        tries of :data:`~coretray_cli.gait.collocation.WARM_OPTIONS`) or "refine" (primal)."""
        prob = self.problem
        solver = self._solver(tr.n_intervals, mode)
        args = dict(p=tr.params(TL), lbx=tr.lbx, ubx=tr.ubx, lbg=tr.lbg, ubg=tr.ubg, x0=x0)
        if mode in ("warm", "fast"):
            args.update(lam_x0=lam_x, lam_g0=lam_g)
        t0 = time.perf_counter()
        sol = solver(**args)
        elapsed = time.perf_counter() - t0
        st = solver.stats()
        w = np.asarray(sol["x"]).ravel()
        g = np.asarray(sol["g"]).ravel()
        status = str(st["return_status"])
        viol = tr.violation(w, g)
        feasible = status in CONVERGED and viol <= FEASIBILITY_TOL
        X, U, tf = tr.unpack(w)
        phase = tr.phase
        full = prob.functions["full"].map(tr.n_points)
        x6, uu, grf = (np.asarray(v).T for v in full(X.T, U.T, phase[None, :], tf))
        _, strike = prob.boundary(X[0], X[-1], tf, TL)
        sv = np.asarray(strike).ravel()
        mu = prob.cfg.mu
        i_n = sv[1]
        i_t = (sv[3] - sv[2]) / 2.0          # rows are mu I_N - I_T and mu I_N + I_T
        check = StrikeCheck(descent_speed=float(sv[0]), normal_impulse=float(i_n),
                            tangential_impulse=float(i_t), liftoff_speed=float(sv[4]), mu=mu)
        foot = np.asarray(prob.functions["foot"].map(tr.n_points)(X.T, U.T, phase[None, :], tf)).T
        swing = swing_check(foot[:, 0], foot[:, 2])
        defect = local_defect(prob, tr, w) if checks else float("nan")
        return GaitSolution(
            TL=float(TL), feasible=bool(feasible), solver_status=status, iterations=int(st["iter_count"]),
            solve_time_s=elapsed, t_f=tf, objective=float(sol["f"]), max_constraint_violation=viol,
            local_defect=defect, time=phase * tf, x=x6, u=uu, grf=grf, strike=check, swing=swing,
            nodes=tr.nodes.copy(), defect_history=[defect] if checks else [],
            w=w, lam_x=np.asarray(sol["lam_x"]).ravel(), lam_g=np.asarray(sol["lam_g"]).ravel())

    def sweep(self, tls: Sequence[float], *, warm: bool = True, start: float | None = 0.3,
              checks: bool = True, improve: bool = True,
              progress: Callable[[int], None] | None = None) -> list[GaitSolution]:
        """Solve every TL (m); returns the solutions in ascending TL.

        With ``warm``, the TL nearest ``start`` is solved cold, then the sweep goes up and
        then down from it, each TL warm-started from the last feasible neighbour on its way.
        With ``improve`` (and ``warm``) a second pass follows (:meth:`improve`).
        """
        order = sweep_order(tls, start)
        done: dict[float, GaitSolution] = {}
        first = order[0]
        for tl in order:
            neighbour = None
            if warm and tl != first:
                chain = [t for t in order[: order.index(tl)]
                         if (t - first) * (tl - first) > 0 or t == first]
                # the nearest feasible TLs on the way from the start (else the nearest tried)
                feas = sorted((t for t in chain if done[t].feasible), key=lambda t: abs(t - tl))
                pick = feas or sorted(chain, key=lambda t: abs(t - tl))
                neighbour = done[pick[0]] if pick else None
            done[tl] = self.reach(tl, neighbour, checks=checks)
            if progress:
                progress(1)
        self.improved = self.improve(done, checks=checks) if warm and improve else []
        return [done[t] for t in sorted(done)]

    def reach(self, TL: float, warm_from: GaitSolution | None, *, checks: bool = True,
              depth: int = CONTINUATION_DEPTH) -> GaitSolution:
        """Solve ``TL`` warm from a neighbour, halving the step in TL where that fails.

        If the warm start fails, the TL halfway to the neighbour is reached first and
        ``TL`` then from there, each by :meth:`reach` with one halving less (at most
        ``2^(depth+1) - 1`` solves, steps not below :data:`MIN_CONTINUATION_STEP`). The
        intermediate step lengths are only stepping stones (solved on the starting mesh,
        not reported); the answer lists them in ``via``. A cold solve is returned as is.
        """
        sol = self.solve(TL, warm_from, checks=checks)
        if sol.feasible or warm_from is None or depth <= 0:
            return sol
        mid = round(0.5 * (TL + warm_from.TL), 12)
        if abs(mid - warm_from.TL) < MIN_CONTINUATION_STEP:
            return sol
        stone = self.reach(mid, warm_from, checks=False, depth=depth - 1)
        if not stone.feasible:
            return sol
        again = self.reach(TL, stone, checks=checks, depth=depth - 1)
        if not again.feasible:
            return sol
        again.via = stone.via + [mid] + again.via
        return again

    def improve(self, done: dict[float, GaitSolution], *, checks: bool = True) -> list[float]:
        """Second pass over a sweep: re-solve a TL from a neighbour that did better; returns the TLs replaced.

        Up the sorted TLs and then down, a TL is solved again, warm from its neighbour
        just passed, when it has no gait or the neighbour's objective is lower by more
        than :data:`IMPROVE_TRIGGER` (relative). The answer replaces the old one when it is
        better (:func:`better`). A nonconvex NLP has many local answers, and a one-way
        sweep keeps whichever the cold start fell into; this carries the better one
        across the sweep. ``done`` is updated in place; the time of every attempt,
        kept or not, is in :attr:`improve_time_s`.
        """
        tls = sorted(done)
        replaced: list[float] = []
        t0 = time.perf_counter()
        for seq in (tls, tls[::-1]):
            for prev, tl in zip(seq, seq[1:]):
                nb, cur = done[prev], done[tl]
                if not nb.feasible:
                    continue
                if cur.feasible and not nb.objective < cur.objective - IMPROVE_TRIGGER * abs(cur.objective):
                    continue
                cand = self.solve(tl, nb, checks=checks)
                if better(cand, cur):
                    done[tl] = cand
                    replaced.append(tl)
        self.improve_time_s = time.perf_counter() - t0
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


def sweep_order(tls: Sequence[float], start: float | None = 0.3) -> list[float]:
    """The order in which a sweep visits ``tls``: from the one nearest ``start`` up, then down."""
    vals = sorted({round(float(t), 12) for t in tls})
    if not vals:
        raise ValueError("no step lengths")
    s = vals[0] if start is None else min(vals, key=lambda t: (abs(t - start), t))
    up = [t for t in vals if t > s]
    down = [t for t in vals if t < s][::-1]
    return [s] + up + down


def parse_tl(text: str) -> list[float]:
    """``"0.3"``, ``"0.1,0.2"`` or ``"start:stop:step"`` (stop included) as a list of TL (m)."""
    text = text.strip()
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise ValueError("a range is start:stop:step")
        a, b, step = (float(p) for p in parts)
        if step <= 0 or b < a:
            raise ValueError("a range needs step > 0 and stop >= start")
        n = int(np.floor((b - a) / step + 1e-9)) + 1
        return [round(a + i * step, 10) for i in range(n)]
    return [float(p) for p in text.split(",") if p.strip()]


@dataclass
class GaitRun:
    """Everything ``solve-gait`` writes: the problem, the solutions and how they were found."""

    problem: GaitProblem
    solutions: list[GaitSolution]
    order: list[float]
    warm: bool
    n_intervals: int
    build_time_s: float
    ps_path: str = ""
    refinement: MeshRefinement | None = None
    sizes_built: list = field(default_factory=list)
    transcription: str = HermiteSimpson().description
    improved: list = field(default_factory=list)
    improve_time_s: float = 0.0
    second_pass: bool = False

    def datasets(self) -> dict:
        """Per TL a group ``gaits/TL_<TL>/`` and the ``summary/`` datasets."""
        from coretray_cli.io.artifacts import Dataset
        out = {}
        for s in self.solutions:
            g = f"gaits/{group_name(s.TL)}"
            out[f"{g}/time"] = Dataset(s.time, "s", "collocation points (nodes and interval midpoints)")
            out[f"{g}/x"] = Dataset(s.x, "rad, rad, m, rad/s, rad/s, m/s",
                                    "state [q_st, q_sw, d_t, qd_st, qd_sw, d_t_dot]")
            out[f"{g}/u"] = Dataset(s.u, "N m, N", "inputs [u1 hip torque, u2 rail force]")
            out[f"{g}/grf"] = Dataset(s.grf, "N", "stance-foot force [F_T along, F_N normal to the ground]")
            out[f"{g}/mesh"] = Dataset(s.nodes, "1", "mesh node phases s_k = t_k / t_f (N + 1)")
        rows = [s.summary_row for s in self.solutions]
        units = {"TL": "m", "feasible": "1", "strikes_valid": "1", "swing_valid": "1", "t_f": "s", "peak_u1": "N m",
                 "peak_u2": "N", "min_FN": "N", "iterations": "1", "solve_time_s": "s",
                 "n_intervals": "1", "local_defect": "rad, rad/s (m, m/s)"}
        for key, unit in units.items():
            vals = np.array([r[key] for r in rows])
            out[f"summary/{key}"] = Dataset(vals, unit)
        return out

    def group_attrs(self) -> dict:
        attrs = {}
        for s in self.solutions:
            a = {"TL": s.TL, "feasible": s.feasible, "solver_status": s.solver_status,
                 "iterations": s.iterations, "solve_time_s": s.solve_time_s, "t_f": s.t_f,
                 "objective": s.objective, "max_constraint_violation": s.max_constraint_violation,
                 "local_defect": s.local_defect, "n_intervals": s.n_intervals,
                 "refinement_rounds": s.refinement_rounds,
                 "defect_history": np.asarray(s.defect_history, float),
                 "warm_start_from": "none" if s.warm_from is None else f"{s.warm_from:.6g}",
                 "continuation_via": np.asarray(s.via, float)}
            a.update(s.strike.as_attrs())
            if s.swing is not None:
                a.update(s.swing.as_attrs())
            attrs[f"gaits/{group_name(s.TL)}"] = a
        return attrs

    def artifact_attrs(self) -> dict:
        p = self.problem
        x0, xf, tf = p.initial_guess()
        return {
            "objective": p.objective, "ps_tolerance": p.ps_tolerance, "impact": p.impact_variant,
            "step_time": "free" if p.step_time is None else p.step_time,
            "strike_constraints": "physically valid" if p.valid_strikes else "paper eq. (5) as printed",
            "swing_constraint": ("one forward swing per step (a wind-up before and a retraction after it "
                                 "allowed)") if p.single_swing else "none (eq. 5 as printed)",
            "transcription": self.transcription, "n_intervals": self.n_intervals,
            "mesh_refinement": self._refinement_attrs(),
            "initial_guess": {"x0": list(x0), "xf": list(xf), "t_f": tf,
                              "interpolation": "straight line in the state, zero inputs"},
            "warm_start": self.warm, "sweep_order": [float(t) for t in self.order],
            "second_pass": {"enabled": self.second_pass, "replaced": [float(t) for t in self.improved],
                            "time_s": self.improve_time_s, "trigger": IMPROVE_TRIGGER,
                            "margin": IMPROVE_MARGIN},
            "ps": self.ps_path, "ps_coefficients": [float(c) for c in p.ps.coefficients],
            "ps_cycle_duration": p.ps.cycle_duration, "mount_offset": p.cfg.mount_offset,
            "build_time_s": self.build_time_s,
            "n_feasible": sum(s.feasible for s in self.solutions),
            "n_strikes_valid": sum(s.feasible and s.strike.valid for s in self.solutions),
            "n_swing_valid": sum(bool(s.summary_row["swing_valid"]) for s in self.solutions),
            "n_valid": sum(s.physically_valid for s in self.solutions),
        }


    def _refinement_attrs(self) -> dict:
        r = self.refinement
        if r is None or not r.enabled:
            return {"enabled": False}
        return {"enabled": True, "defect_tol": r.tol, "defect_units": "rad, rad/s (m, m/s)",
                "max_intervals": r.max_intervals, "max_rounds": r.max_rounds, "interval_multiple": r.multiple,
                "safety": r.safety, "rule": "split intervals by predicted defect e_k / n_k^5 (greedy)",
                "sizes_built": [int(n) for n in self.sizes_built]}


def group_name(TL: float) -> str:
    """``TL_0.300`` (mm resolution; finer TL keep more digits)."""
    txt = f"{TL:.3f}"
    if abs(float(txt) - TL) > 1e-12:
        txt = f"{TL:.6g}"
    return f"TL_{txt}"


def run_solve_gait(problem: GaitProblem, tls: Sequence[float], *, n_intervals: int = DEFAULT_INTERVALS,
                   warm: bool = True, start: float | None = 0.3, progress: Callable[[int], None] | None = None,
                   ps_path: str = "", refinement: MeshRefinement | None = MeshRefinement(),
                   controls: str = "linear", improve: bool = True) -> GaitRun:
    """The ``solve-gait`` stage: solve every TL (m) from ``n_intervals``, refine, check each answer.

    ``controls``: the inputs' representation in the transcription ("linear" or "quadratic",
    :class:`~coretray_cli.gait.collocation.HermiteSimpson`); ``improve``: the sweep's second
    pass (:meth:`GaitSolver.improve`).
    """
    method = HermiteSimpson(n_intervals, controls=controls)
    solver = GaitSolver(problem, n_intervals, method=method, refinement=refinement)
    sols = solver.sweep(tls, warm=warm, start=start, improve=improve, progress=progress)
    return GaitRun(problem, sols, sweep_order(tls, start), warm, n_intervals, solver.build_time_s, ps_path,
                   refinement, solver.sizes_built, method.description, list(solver.improved),
                   solver.improve_time_s, warm and improve)
