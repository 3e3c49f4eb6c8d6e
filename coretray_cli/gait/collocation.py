"""Hermite–Simpson direct collocation of a :class:`~coretray_cli.gait.problem.GaitProblem`.

The how, kept apart from the what. On ``N`` intervals of the normalised step phase
``s in [0, 1]`` (``h_k = t_f (s_{k+1} - s_k)`` in time) the states and inputs are decision
variables at the nodes and at the interval midpoints (separated form). Per interval::

    x_m     = (x_k + x_{k+1}) / 2 + h / 8 (f_k - f_{k+1})          (Hermite interpolant)
    x_{k+1} = x_k + h / 6 (f_k + 4 f_m + f_{k+1})                   (Simpson quadrature)

a 4th-order method (local error O(h^5)). The inputs are piecewise linear by default
(``controls="linear"``: ``u_m = (u_k + u_{k+1}) / 2`` as an equality constraint).
With free midpoint inputs (``"quadratic"``) a node offset ``+d`` against a midpoint
offset ``-d/2`` leaves Simpson's sum unchanged for inputs that enter the dynamics
affinely, so wherever a state constraint is active (the swing foot held still before
it swings through) the node inputs drift away from the midpoint ones: an input
that chatters between the points with no effect on the motion. Linear inputs remove
that direction (the node-to-node zigzag that remains where a state bound is active
is the objective's input-rate regulariser's to remove).

The dynamics are imposed implicitly: each point also carries the accelerations ``a`` of
the state's coordinates, ``dx/dt = [qd, a]``, with the equation of motion
``M(q) qdd + C qd + G = B u`` as an equality constraint at the point. Its second
derivatives are a fraction of those of the explicit ``M^-1`` form, and the exact
Hessian is what an Ipopt iteration spends most of its time on.

A problem may also bound the step's means of a vector of integrands (its optional
``mean`` function with ``mean_bounds()`` and ``mean_names``), integrated over the step's
phase by Simpson's rule: the coupled walker's RMS tilt torque.

A cycle of ``K`` steps (the problem's ``steps_per_cycle``) has ``K`` copies of the
2N + 1 points on one mesh, linked through the impact map. The decision vector is the
points' ``[x, u, a]`` step by step, then ``t_f``, then the problem's extras (the ball's
phase, the mount offset, the elastic deviation, the single-swing phases). Path
constraints hold at all points; the objective is integrated by Simpson's rule (its
input-rate term node to node, exact for linear inputs), and Ipopt gets the exact
Hessian of the Lagrangian from casadi's automatic differentiation.

The NLP parameters are the step length TL and the N + 1 node phases: one NLP per
number of intervals serves a whole sweep and any mesh of that size (a refined,
non-uniform mesh of :mod:`coretray_cli.gait.refine` needs no new build).
:meth:`Transcription.on_mesh` gives the same NLP on other nodes.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from coretray_cli.gait.defaults import DEFAULT_INTERVALS
from coretray_cli.gait.problem import GaitProblem

#: Input representations: node-to-node linear (midpoint = mean) or free midpoint values.
CONTROLS = ("linear", "quadratic")


#: Ipopt options shared by cold and warm solves.
IPOPT_OPTIONS = {
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "print_time": False,
    "ipopt.tol": 1e-8,
    "ipopt.constr_viol_tol": 1e-8,
    "ipopt.max_iter": 1000,
    "ipopt.hessian_approximation": "exact",
}
#: Extra options of a warm start from a neighbouring solution (primal and dual), in two
#: tries. First the adaptive barrier update from mu = 1e-6, capped at FAST_WARM_MAX_ITER
#: iterations: where the neighbour's active set carries over it converges in a handful.
#: Where it does not, steps against nearly active inequalities were cut to ~0.2 % of the
#: Newton step for hundreds of iterations (single-swing gaits, TL 0.45 -> 0.41 on the
#: sample PS); then the monotone update from mu = 1e-4 follows (25-37 iterations there), capped
#: at 150 iterations (beyond which it has not been seen to converge; the solver then restarts
#: the barrier from the neighbour's primal point).
#: 15 iterations cover the quick case (eq. 5 without the swing constraint: 6-9 per TL).
WARM_OPTIONS = {
    "ipopt.mu_strategy": "monotone",
    "ipopt.warm_start_init_point": "yes",
    "ipopt.warm_start_bound_push": 1e-8,
    "ipopt.warm_start_bound_frac": 1e-8,
    "ipopt.warm_start_slack_bound_push": 1e-8,
    "ipopt.warm_start_slack_bound_frac": 1e-8,
    "ipopt.warm_start_mult_bound_push": 1e-8,
    "ipopt.mu_init": 1e-4,
    "ipopt.max_iter": 150,
}
FAST_WARM_MAX_ITER = 15
#: Runge-Kutta substeps per interval of the local-defect check. With 64 intervals of a 2.3 s step
#: a substep is 2 ms; on the sample gaits the defects agree with DOP853 at rtol 1e-11 to 1.4e-5
#: (measured while the path's second derivative still jumped where its phase wraps; the smooth
#: periodic path has no such jump), 1.4 % of the 1e-3 tolerance, at a quarter of the cost.
DEFECT_SUBSTEPS = 16
#: The interval integrators, one per problem (built on first use).
_FLOWS: dict = {}

FAST_WARM_OPTIONS = {"ipopt.mu_strategy": "adaptive", "ipopt.mu_init": 1e-6, "ipopt.max_iter": FAST_WARM_MAX_ITER}


@dataclass(frozen=True)
class Block:
    """A block of the constraint vector: its rows, the step it belongs to and its rows' names."""

    name: str
    step: int
    rows: slice
    row_names: tuple = ()


@dataclass
class Transcription:
    """The NLP of one problem on one mesh, with its solvers, (un)packing and accuracy checks."""

    problem: GaitProblem
    n_intervals: int
    nlp: dict
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    blocks: list = field(default_factory=list)
    nodes: np.ndarray = None
    error_order: int = 5

    def __post_init__(self):
        if self.nodes is None:
            self.nodes = np.linspace(0.0, 1.0, self.n_intervals + 1)
        self.nodes = np.asarray(self.nodes, float)
        if self.nodes.size != self.n_intervals + 1 or self.nodes[0] != 0.0 or self.nodes[-1] != 1.0 \
                or not np.all(np.diff(self.nodes) > 0):
            raise ValueError(f"a mesh of {self.n_intervals} intervals needs {self.n_intervals + 1} increasing "
                             "node phases from 0 to 1")

    def on_mesh(self, nodes: np.ndarray) -> "Transcription":
        """The same NLP (same N) on other node phases ``nodes``, ``0 = s_0 < ... < s_N = 1``."""
        return replace(self, nodes=np.asarray(nodes, float).copy())

    def params(self, TL: float) -> np.ndarray:
        """NLP parameter vector ``[TL, s_0, ..., s_N]`` (m, then phases)."""
        return np.concatenate([[float(TL)], self.nodes])

    # ------------------------------------------------------------------ layout
    @property
    def K(self) -> int:
        return self.problem.K

    @property
    def n_points(self) -> int:
        """Collocation points of one step (nodes and midpoints)."""
        return 2 * self.n_intervals + 1

    @property
    def phase(self) -> np.ndarray:
        """Normalised step phase of the collocation points (nodes and midpoints)."""
        out = np.empty(self.n_points)
        out[0::2] = self.nodes
        out[1::2] = 0.5 * (self.nodes[:-1] + self.nodes[1:])
        return out

    @property
    def n_var(self) -> int:
        """Decision variables of one point: ``[x, u, a]``."""
        p = self.problem
        return p.nx + p.nu + p.na

    @property
    def n_step(self) -> int:
        """Decision variables of one step's points."""
        return self.n_points * self.n_var

    @property
    def n_body(self) -> int:
        """Number of decision variables of all steps' points (before t_f)."""
        return self.K * self.n_step

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, np.ndarray]:
        """``(X (K, 2N+1, nx), U (K, 2N+1, nu), A (K, 2N+1, na), t_f, e)`` from the decision vector ``w``."""
        w = np.asarray(w, float).ravel()
        nx, nu = self.problem.nx, self.problem.nu
        body = w[: self.n_body].reshape(self.K, self.n_points, self.n_var)
        return (body[..., :nx].copy(), body[..., nx: nx + nu].copy(), body[..., nx + nu:].copy(),
                float(w[self.n_body]), w[self.n_body + 1:].copy())

    def pack(self, X: np.ndarray, U: np.ndarray, t_f: float, e: np.ndarray, A: np.ndarray | None = None) -> np.ndarray:
        """Decision vector from states ``X`` and inputs ``U`` (K, 2N + 1, .), the step time ``t_f`` (s) and
        the extras ``e``; the accelerations ``A`` default to the explicit dynamics' at the points."""
        X = np.reshape(X, (self.K, self.n_points, -1))
        U = np.reshape(U, (self.K, self.n_points, -1))
        A = self.accelerations(X, U, t_f, e) if A is None else np.reshape(A, (self.K, self.n_points, -1))
        body = np.concatenate([X, U, A], axis=2).ravel()
        return np.concatenate([body, [t_f], np.asarray(e, float).ravel()])

    def accelerations(self, X: np.ndarray, U: np.ndarray, t_f: float, e: np.ndarray) -> np.ndarray:
        """The states' accelerations (K, 2N + 1, na) from the explicit dynamics at the points, for states
        ``X``, inputs ``U``, step time ``t_f`` (s) and extras ``e``."""
        f = self.problem.functions["f"].map(self.n_points)
        na = self.problem.na
        out = [np.asarray(f(X[k].T, U[k].T, self.phase[None, :], t_f, e, k)).T[:, na:] for k in range(self.K)]
        return np.nan_to_num(np.stack(out), nan=0.0, posinf=0.0, neginf=0.0)

    def extras_guess(self) -> np.ndarray:
        return np.array([ex.guess for ex in self.problem.extras], float)

    def initial_guess(self, extras: dict | None = None, TL: float | None = None) -> np.ndarray:
        """Straight line between the problem's guessed x(0) and x(t_f) (mirrored postures for ``TL``,
        else the paper's), zero inputs, the extras' guesses (``extras`` overrides some by name)."""
        prob = self.problem
        x0, xf, tf = prob.initial_guess(TL)
        s = self.phase[:, None]
        X = np.stack([prob.reduce_state((1 - s) * x0 + s * xf)] * self.K)
        U = np.zeros((self.K, self.n_points, prob.nu))
        e = self.extras_guess()
        for name, value in (extras or {}).items():
            i = prob.extra_index(name)
            if i is not None:
                e[i] = value
        return np.clip(self.pack(X, U, tf, e), self.lbx, self.ubx)

    def solver(self, warm: bool = False, extra: dict | None = None, fast: bool = False) -> ca.Function:
        """An Ipopt solver of this NLP (``warm`` uses the warm-start options, ``fast`` their first try;
        ``extra`` adds options)."""
        opts = dict(IPOPT_OPTIONS)
        if warm:
            opts.update(WARM_OPTIONS)
            if fast:
                opts.update(FAST_WARM_OPTIONS)
        opts.update(extra or {})
        return ca.nlpsol("gait", "ipopt", self.nlp, opts)

    def violation(self, w: np.ndarray, g: np.ndarray) -> float:
        """Largest violation of a bound or constraint at ``w`` (constraint values ``g``)."""
        w, g = np.asarray(w).ravel(), np.asarray(g).ravel()
        vx = np.maximum(self.lbx - w, 0).max(initial=0) if w.size else 0.0
        vx = max(vx, np.maximum(w - self.ubx, 0).max(initial=0))
        vg = max(np.maximum(self.lbg - g, 0).max(initial=0), np.maximum(g - self.ubg, 0).max(initial=0))
        return float(max(vx, vg))

    # ------------------------------------------------------------------ accuracy
    def interval_defects(self, w: np.ndarray) -> np.ndarray:
        """Per interval (N,), the largest state error of the answer ``w`` when each interval is
        re-integrated from its node to the next.

        The maximum over the cycle's steps. Each interval is integrated in its local time
        ``tau in [0, 1]`` by :data:`DEFECT_SUBSTEPS` classical Runge-Kutta steps of the explicit
        dynamics, the inputs following the transcription's quadratic through the interval's
        node, midpoint and end values, d_t the path exactly (or its state): all intervals in one
        mapped call. Units are those of the states (rad, m, rad/s, m/s). Replaying u(t) over the
        whole step from x(0) is no measure of accuracy: the open-loop gait is unstable.
        """
        Xs, Us, _, tf, e = self.unpack(w)
        N = self.n_intervals
        flow = self.problem_flow().map(N)
        s0 = self.nodes[:-1][None, :]
        ds = np.diff(self.nodes)[None, :]
        worst = np.zeros(N)
        for k in range(self.K):
            X, U = Xs[k], Us[k]
            end = np.asarray(flow(X[0:-1:2].T, U[0:-1:2].T, U[1::2].T, U[2::2].T, s0, ds, tf, e, k))
            err = np.abs(end - X[2::2].T).max(axis=0)
            worst = np.maximum(worst, np.where(np.isfinite(err), err, np.inf))
        return worst

    def problem_flow(self) -> ca.Function:
        """``(x_a, u_a, u_m, u_b, s_a, ds, t_f, e, k) -> x_b``: one interval integrated by RK4 substeps."""
        cached = _FLOWS.get(id(self.problem))
        if cached is not None and cached[0] is self.problem:
            return cached[1]
        prob = self.problem
        f = prob.functions["f"]
        x = ca.SX.sym("x", prob.nx)
        ua, um, ub = (ca.SX.sym(n, prob.nu) for n in ("u_a", "u_m", "u_b"))
        s_a, ds, tf, k = ca.SX.sym("s_a"), ca.SX.sym("ds"), ca.SX.sym("t_f"), ca.SX.sym("k")
        e = ca.SX.sym("e", len(prob.extras))

        def rhs(xv, tau):
            u = 2 * (tau - 0.5) * (tau - 1) * ua - 4 * tau * (tau - 1) * um + 2 * tau * (tau - 0.5) * ub
            return tf * ds * f(xv, u, s_a + tau * ds, tf, e, k)

        h = 1.0 / DEFECT_SUBSTEPS
        xi = x
        for i in range(DEFECT_SUBSTEPS):
            t = i * h
            k1 = rhs(xi, t)
            k2 = rhs(xi + h / 2 * k1, t + h / 2)
            k3 = rhs(xi + h / 2 * k2, t + h / 2)
            k4 = rhs(xi + h * k3, t + h)
            xi = xi + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        fn = ca.Function("interval_flow", [x, ua, um, ub, s_a, ds, tf, e, k], [xi])
        _FLOWS[id(prob)] = (prob, fn)
        return fn

    def local_defect(self, w: np.ndarray) -> float:
        """Largest :meth:`interval_defects` of ``w`` (state units: rad, m, rad/s, m/s)."""
        return float(np.max(self.interval_defects(w)))

    def interpolate(self, w: np.ndarray, new: "Transcription") -> np.ndarray:
        """Decision vector on ``new``'s mesh from a solution ``w`` on this one.

        States by the cubic Hermite interpolant of each old interval (its node values and
        the dynamics f there; the midpoint is that cubic's by the collocation constraint),
        inputs by the quadratic through the old node, midpoint and end; t_f and the extras kept.
        """
        Xs, Us, _, tf, e = self.unpack(w)
        f = self.problem.functions["f"].map(self.n_points)
        old, s = self.nodes, new.phase
        j = np.clip(np.searchsorted(old, s, side="right") - 1, 0, self.n_intervals - 1)
        ds = (old[j + 1] - old[j])[:, None]
        tau = ((s - old[j]) / ds[:, 0])[:, None]
        h00, h10 = 2 * tau ** 3 - 3 * tau ** 2 + 1, tau ** 3 - 2 * tau ** 2 + tau
        h01, h11 = -2 * tau ** 3 + 3 * tau ** 2, tau ** 3 - tau ** 2
        L0, L1, L2 = 2 * (tau - 0.5) * (tau - 1), -4 * tau * (tau - 1), 2 * tau * (tau - 0.5)
        Xn, Un = [], []
        for k in range(self.K):
            X, U = Xs[k], Us[k]
            F = np.asarray(f(X.T, U.T, self.phase[None, :], tf, e, k)).T * tf       # dx/ds
            xa, xb, fa, fb = X[2 * j], X[2 * j + 2], F[2 * j] * ds, F[2 * j + 2] * ds
            Xn.append(h00 * xa + h10 * fa + h01 * xb + h11 * fb)
            Un.append(L0 * U[2 * j] + L1 * U[2 * j + 1] + L2 * U[2 * j + 2])
        return np.clip(new.pack(np.stack(Xn), np.stack(Un), tf, e), new.lbx, new.ubx)

    def with_band(self, row_name: str, lo: float, hi: float) -> "Transcription":
        """The same NLP with the bounds of the path-constraint row ``row_name`` (e.g. the PS tolerance
        band) set to ``[lo, hi]`` at every point: bounds are solve-time data, so no rebuild."""
        lbg, ubg = self.lbg.copy(), self.ubg.copy()
        for b in self.blocks:
            if b.name != "path":
                continue
            npath = len(b.row_names)
            idx = np.arange(b.rows.start, b.rows.stop)[b.row_names.index(row_name)::npath]
            lbg[idx], ubg[idx] = lo, hi
        return replace(self, lbg=lbg, ubg=ubg)

    # ------------------------------------------------------------------ constraint names
    def active_constraints(self, w: np.ndarray, g: np.ndarray, lam_x: np.ndarray, lam_g: np.ndarray,
                           *, tol: float = 1e-6, rel: float = 1e-6) -> list[str]:
        """Names of the inequality constraints and bounds active at ``w`` (constraint values ``g``,
        multipliers ``lam_x`` of the bounds and ``lam_g`` of the constraints).

        An entry is active when it is within ``tol`` of a bound and its multiplier exceeds
        ``rel`` times the largest multiplier of any inequality. Each name says where: the
        steps and the phase range of the points (``s 0.12-0.40``), or the strike.
        """
        prob = self.problem
        w, g = np.asarray(w, float).ravel(), np.asarray(g, float).ravel()
        lam_x, lam_g = np.asarray(lam_x, float).ravel(), np.asarray(lam_g, float).ravel()
        ineq_g = self.lbg != self.ubg
        scale = max(np.abs(lam_g[ineq_g]).max(initial=0.0), np.abs(lam_x[self.lbx != self.ubx]).max(initial=0.0))
        if scale == 0.0:
            return []
        thr = rel * scale
        hits: dict[str, list[float]] = {}

        def add(name, s):
            hits.setdefault(name, []).append(s)

        at_lo_x = (np.abs(w - self.lbx) <= tol) & (lam_x < -thr) & (self.lbx != self.ubx)
        at_hi_x = (np.abs(w - self.ubx) <= tol) & (lam_x > thr) & (self.lbx != self.ubx)
        full_names = prob.state_names
        names = [full_names[i] for i in (prob.legs + [prob.nq + i for i in prob.legs])] if prob.exact \
            else full_names
        names = names + prob.input_names[: prob.nu] + [f"{n}_ddot" for n in names[: prob.na]]
        phase = self.phase
        for i in np.flatnonzero(at_lo_x | at_hi_x):
            side = "lower" if at_lo_x[i] else "upper"
            if i < self.n_body:
                k, rem = divmod(i, self.n_step)
                pt, var = divmod(rem, self.n_var)
                add(f"{names[var]} {side} bound", k + phase[pt])
            elif i == self.n_body:
                add(f"step time {side} bound", np.nan)
            else:
                add(f"{prob.extras[i - self.n_body - 1].name} {side} bound", np.nan)
        at_lo_g = (np.abs(g - self.lbg) <= tol) & (lam_g < -thr) & ineq_g
        at_hi_g = (np.abs(g - self.ubg) <= tol) & (lam_g > thr) & ineq_g
        active = at_lo_g | at_hi_g
        for b in self.blocks:
            idx = np.flatnonzero(active[b.rows])
            if not idx.size:
                continue
            if b.name == "path":
                npath = len(b.row_names)
                for r in idx:
                    pt, row = divmod(r, npath)
                    add(b.row_names[row], b.step + phase[pt])
            else:
                for r in idx:
                    add(b.row_names[r] if b.row_names else b.name, b.step + 1.0 if b.name == "strike" else np.nan)
        out = []
        for name, where in hits.items():
            where = np.array(where, float)
            fin = where[np.isfinite(where)]
            if not fin.size:
                out.append(name)
            elif np.all(np.isclose(fin, np.round(fin))) and "strike" in name:
                out.append(f"{name} (at {'the strike' if self.K == 1 else f'{fin.size} strikes'})")
            else:
                out.append(f"{name} ({fin.size} points, s {fin.min():.2f}-{fin.max():.2f})")
        return out


@dataclass(frozen=True)
class HermiteSimpson:
    """Hermite–Simpson (separated) collocation on ``n_intervals`` equal intervals.

    ``controls``: "linear" (default, inputs piecewise linear) or "quadratic" (free
    midpoint inputs, piecewise quadratic); module docstring.
    """

    n_intervals: int = DEFAULT_INTERVALS
    controls: str = "linear"
    #: order of the local state error in the interval length (e ~ h^5)
    error_order: int = 5

    def __post_init__(self):
        if self.controls not in CONTROLS:
            raise ValueError(f"controls must be one of {', '.join(CONTROLS)}, not {self.controls!r}")

    @property
    def description(self) -> str:
        """What the transcription is, for an artifact's attributes."""
        kind = "piecewise linear" if self.controls == "linear" else "piecewise quadratic (free midpoints)"
        return f"Hermite-Simpson (separated), inputs {kind}, exact Hessian"

    def transcribe(self, problem: GaitProblem) -> Transcription:
        """Build the NLP of ``problem``: ``min J(w; p) s.t. g(w; p) in [lbg, ubg], w in [lbx, ubx]``,
        ``p = [TL, nodes]``."""
        N = self.n_intervals
        if N < 2:
            raise ValueError("at least 2 intervals")
        K, nx, nu, na = problem.K, problem.nx, problem.nu, problem.na
        npt = 2 * N + 1
        nv = nx + nu + na
        nstep = npt * nv
        w = ca.SX.sym("w", K * nstep + 1 + len(problem.extras))
        p = ca.SX.sym("p", N + 2)
        TL, sn = p[0], p[1:]
        tf, e = w[K * nstep], w[K * nstep + 1:]
        s = [sn[i // 2] if i % 2 == 0 else 0.5 * (sn[i // 2] + sn[i // 2 + 1]) for i in range(npt)]

        def var(k, i, lo, hi):
            return w[k * nstep + i * nv + lo: k * nstep + i * nv + hi]

        X = [[var(k, i, 0, nx) for i in range(npt)] for k in range(K)]
        U = [[var(k, i, nx, nx + nu) for i in range(npt)] for k in range(K)]
        A = [[var(k, i, nx + nu, nv) for i in range(npt)] for k in range(K)]
        J = problem.extra_cost(tf, e)
        rows: list = []          # (name, step, expr, lo, hi, row_names)
        for k in range(K):
            J_k, step_rows = self._step(problem, k, X, U, A, s, sn, tf, e, TL)
            J += J_k
            rows += step_rows
        ex, elo, ehi, enames = problem.extra_constraints(e)
        if ex:
            rows.append(("extras", 0, ca.vertcat(*ex), np.array(elo), np.array(ehi), tuple(enames)))
        g_all, lbg, ubg, blocks, start = [], [], [], [], 0
        for name, k, expr, lo, hi, rn in rows:
            g_all.append(expr)
            lbg.append(lo)
            ubg.append(hi)
            blocks.append(Block(name, k, slice(start, start + expr.shape[0]), rn))
            start += expr.shape[0]
        xlo, xhi = problem.state_bounds()
        ulo, uhi = problem.control_bounds()
        tlo, thi = problem.t_f_bounds()
        point_lo = np.tile(np.concatenate([xlo, ulo, np.full(na, -np.inf)]), K * npt)
        point_hi = np.tile(np.concatenate([xhi, uhi, np.full(na, np.inf)]), K * npt)
        lbx = np.concatenate([point_lo, [tlo], [ex.lo for ex in problem.extras]])
        ubx = np.concatenate([point_hi, [thi], [ex.hi for ex in problem.extras]])
        nlp = {"x": w, "p": p, "f": J, "g": ca.vertcat(*g_all)}
        return Transcription(problem, N, nlp, lbx, ubx, np.concatenate(lbg), np.concatenate(ubg), blocks,
                             np.linspace(0.0, 1.0, N + 1), self.error_order)

    def _step(self, problem: GaitProblem, k: int, X, U, A, s, sn, tf, e, TL):
        """Step ``k``'s objective and constraint rows: collocation, dynamics, path, boundary through
        the strike into step ``k + 1`` (mod K), linear controls, the strike."""
        N, nx = self.n_intervals, problem.nx
        npt = 2 * N + 1
        fns = problem.functions
        nc, scale = problem.n_controls, problem.input_scale()
        args = [(X[k][i], U[k][i], A[k][i], s[i], tf, e, k) for i in range(npt)]
        F = [fns["xdot"](*a) for a in args]
        L = [fns["running"](*a) for a in args]
        Mv = [fns["mean"](*a) for a in args] if "mean" in fns else None   # optional: bounds on step means
        g_col, J, g_mean = [], 0, 0
        for j in range(N):
            a, m, b = 2 * j, 2 * j + 1, 2 * j + 2
            h = tf * (sn[j + 1] - sn[j])
            g_col.append(X[k][m] - 0.5 * (X[k][a] + X[k][b]) - h / 8 * (F[a] - F[b]))
            g_col.append(X[k][b] - X[k][a] - h / 6 * (F[a] + 4 * F[m] + F[b]))
            J += h / 6 * (L[a] + 4 * L[m] + L[b])
            if Mv is not None:
                g_mean += (sn[j + 1] - sn[j]) / 6 * (Mv[a] + 4 * Mv[m] + Mv[b])
            if problem.rate_weight:
                # controls' rate, node to node: exact for piecewise-linear inputs
                J += problem.rate_weight * ca.sumsqr((U[k][b][:nc] - U[k][a][:nc]) / scale) / h
        g_bnd, strike = problem.boundary(X[(k + 1) % problem.K][0], X[k][-1], tf, TL, e, k)
        plo, phi = problem.path_bounds()
        nr = problem.n_residual
        rows = [("collocation", k, ca.vertcat(*g_col), np.zeros(2 * N * nx), np.zeros(2 * N * nx), ()),
                ("dynamics", k, ca.vertcat(*[fns["dynamics"](*a) for a in args]), np.zeros(npt * nr),
                 np.zeros(npt * nr), ()),
                ("path", k, ca.vertcat(*[fns["path"](*a) for a in args]), np.tile(plo, npt), np.tile(phi, npt),
                 tuple(problem.path_names)),
                ("boundary", k, g_bnd, np.zeros(g_bnd.shape[0]), np.zeros(g_bnd.shape[0]), ())]
        if Mv is not None:
            mlo, mhi = problem.mean_bounds()
            rows.append(("mean", k, g_mean, mlo, mhi, tuple(problem.mean_names)))
        if self.controls == "linear":
            g_lin = ca.vertcat(*[U[k][2 * j + 1][:nc] - 0.5 * (U[k][2 * j][:nc] + U[k][2 * j + 2][:nc])
                                 for j in range(N)])
            rows.append(("controls", k, g_lin, np.zeros(N * nc), np.zeros(N * nc), ()))
        if problem.valid_strikes:
            lo = problem.strike_bounds()
            rows.append(("strike", k, strike, lo, np.full(lo.size, np.inf), problem.STRIKE_NAMES))
        return J, rows
