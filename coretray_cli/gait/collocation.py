"""Hermite–Simpson direct collocation of a :class:`~coretray_cli.gait.problem.GaitProblem`.

The how, kept apart from the what. On ``N`` intervals of the normalised phase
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

Intervals are equal by default; a graded mesh (``tail_phase``, ``tail_share``) puts a
share of them into the end of the step. The decision vector is the 2N + 1 points'
``[x, u]``, then ``t_f``, then (with ``single_swing``) the wind-up and retraction
phases ``s_a <= s_r``. Path constraints hold at all 2N + 1 points; the objective is
integrated by Simpson's rule (its input-rate term node to node, exact for linear
inputs), and Ipopt gets the exact Hessian of the Lagrangian from casadi's automatic
differentiation.

The NLP parameters are the step length TL and the N + 1 node phases: one NLP per
number of intervals serves a whole sweep and any mesh of that size (a refined,
non-uniform mesh of :mod:`coretray_cli.gait.refine` needs no new build).
:meth:`Transcription.on_mesh` gives the same NLP on other nodes.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from coretray_cli.gait.problem import GaitProblem

#: Relaxation of the single-swing constraint ``v_sw (s - s_a) (s_r - s) >= -eps`` (m/s, times
#: phase^2). At the switch phases the product vanishes with its gradient in v_sw, and the
#: exact constraint (eps = 0) makes warm starts erratic. Near one switch phase the other factor
#: is of order 1, so at a collocation point 1/128 of the step away the foot may creep the wrong
#: way by about 1e-4 m/s (a fraction of a mm over the step), far below the swing check's 1 cm.
SWING_RELAXATION = 1e-6

#: Input representations: node-to-node linear (midpoint = mean) or free midpoint values.
CONTROLS = ("linear", "quadratic")

#: Default (starting) mesh; solve-gait refines it where the local defect is above its tolerance.
DEFAULT_INTERVALS = 64

#: Graded mesh: TAIL_SHARE of the intervals cover the last TAIL_PHASE of the phase (None: equal).
TAIL_PHASE = None
TAIL_SHARE = 0.5


def mesh_nodes(n_intervals: int, tail_phase: float | None = TAIL_PHASE, tail_share: float = TAIL_SHARE) -> np.ndarray:
    """Node phases ``s_0 = 0 < ... < s_N = 1``: equal intervals, or two uniform parts.

    With ``tail_phase``, ``round(tail_share N)`` intervals cover ``[1 - tail_phase, 1]``
    and the others ``[0, 1 - tail_phase]``.
    """
    N = int(n_intervals)
    if tail_phase is None:
        return np.linspace(0.0, 1.0, N + 1)
    n_tail = min(max(int(round(tail_share * N)), 1), N - 1)
    head = np.linspace(0.0, 1.0 - tail_phase, N - n_tail + 1)
    tail = np.linspace(1.0 - tail_phase, 1.0, n_tail + 1)
    return np.concatenate([head, tail[1:]])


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
#: sample PS); then the monotone update from mu = 1e-4 follows (25-37 iterations there).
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
}
FAST_WARM_MAX_ITER = 15
FAST_WARM_OPTIONS = {"ipopt.mu_strategy": "adaptive", "ipopt.mu_init": 1e-6, "ipopt.max_iter": FAST_WARM_MAX_ITER}


@dataclass
class Transcription:
    """The NLP of one problem on one mesh, with its solvers and (un)packing."""

    problem: GaitProblem
    n_intervals: int
    nlp: dict
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    g_blocks: dict
    nodes: np.ndarray = None

    def __post_init__(self):
        if self.nodes is None:
            self.nodes = np.linspace(0.0, 1.0, self.n_intervals + 1)
        self.nodes = np.asarray(self.nodes, float)
        if self.nodes.size != self.n_intervals + 1 or self.nodes[0] != 0.0 or self.nodes[-1] != 1.0 \
                or not np.all(np.diff(self.nodes) > 0):
            raise ValueError(f"a mesh of {self.n_intervals} intervals needs {self.n_intervals + 1} increasing "
                             "node phases from 0 to 1")

    def on_mesh(self, nodes: np.ndarray) -> "Transcription":
        """The same NLP (same N) on other node phases ``0 = s_0 < ... < s_N = 1``."""
        return replace(self, nodes=np.asarray(nodes, float).copy())

    def params(self, TL: float) -> np.ndarray:
        """NLP parameter vector ``[TL, s_0, ..., s_N]`` (m, then phases)."""
        return np.concatenate([[float(TL)], self.nodes])

    @property
    def n_points(self) -> int:
        return 2 * self.n_intervals + 1

    @property
    def phase(self) -> np.ndarray:
        """Normalised phase of the collocation points (nodes and midpoints)."""
        out = np.empty(self.n_points)
        out[0::2] = self.nodes
        out[1::2] = 0.5 * (self.nodes[:-1] + self.nodes[1:])
        return out

    @property
    def n_body(self) -> int:
        """Number of decision variables of the 2N + 1 points (before t_f)."""
        return self.n_points * (self.problem.nx + self.problem.nu)

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """``(X (2N+1, nx), U (2N+1, nu), t_f)`` from the decision vector."""
        w = np.asarray(w, float).ravel()
        nx, nu = self.problem.nx, self.problem.nu
        body = w[: self.n_body].reshape(self.n_points, nx + nu)
        return body[:, :nx].copy(), body[:, nx:].copy(), float(w[self.n_body])

    def swing_phases(self, w: np.ndarray) -> tuple[float, float]:
        """The single-swing constraint's wind-up and retraction phases ``(s_a, s_r)`` (NaN without it)."""
        w = np.asarray(w, float).ravel()
        if w.size < self.n_body + 3:
            return float("nan"), float("nan")
        return float(w[self.n_body + 1]), float(w[self.n_body + 2])

    def retraction_phase(self, w: np.ndarray) -> float:
        """The single-swing constraint's retraction phase ``s_r`` (NaN without it)."""
        return self.swing_phases(w)[1]

    def pack(self, X: np.ndarray, U: np.ndarray, t_f: float, s_r: float = 1.0, s_a: float = 0.0) -> np.ndarray:
        """Decision vector from states, inputs at the 2N + 1 points, the step time (s_a, s_r if used)."""
        tail = [t_f, s_a, s_r] if self.problem.single_swing else [t_f]
        return np.concatenate([np.hstack([X, U]).ravel(), tail])

    def initial_guess(self) -> np.ndarray:
        """Straight line between the paper's x(0) and x(t_f), zero inputs (s_a = 0, s_r = 1: one forward swing)."""
        x0, xf, tf = self.problem.initial_guess()
        s = self.phase[:, None]
        X6 = (1 - s) * x0 + s * xf
        X = self.problem.reduce_state(X6)
        U = np.zeros((self.n_points, self.problem.nu))
        return np.clip(self.pack(X, U, tf), self.lbx, self.ubx)

    def solver(self, warm: bool = False, extra: dict | None = None, fast: bool = False) -> ca.Function:
        """An Ipopt solver of this NLP (``warm`` uses the warm-start options, ``fast`` their first try)."""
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


@dataclass(frozen=True)
class HermiteSimpson:
    """Hermite–Simpson (separated) collocation on ``n_intervals`` intervals (graded, see :func:`mesh_nodes`).

    ``controls``: "linear" (default, inputs piecewise linear) or "quadratic" (free
    midpoint inputs, piecewise quadratic); module docstring.
    """

    n_intervals: int = DEFAULT_INTERVALS
    tail_phase: float | None = TAIL_PHASE
    tail_share: float = TAIL_SHARE
    controls: str = "linear"

    def __post_init__(self):
        if self.controls not in CONTROLS:
            raise ValueError(f"controls must be one of {', '.join(CONTROLS)}, not {self.controls!r}")

    @property
    def description(self) -> str:
        """What the transcription is, for an artifact's attributes."""
        kind = "piecewise linear" if self.controls == "linear" else "piecewise quadratic (free midpoints)"
        return f"Hermite-Simpson (separated), inputs {kind}, exact Hessian"

    def transcribe(self, problem: GaitProblem) -> Transcription:
        """Build the NLP ``min J(w; p) s.t. g(w; p) in [lbg, ubg], w in [lbx, ubx]``, ``p = [TL, nodes]``.

        The returned transcription carries this method's mesh (:func:`mesh_nodes`).
        """
        N = self.n_intervals
        if N < 2:
            raise ValueError("at least 2 intervals")
        nx, nu = problem.nx, problem.nu
        npt = 2 * N + 1
        fns = problem.functions
        f, path, running = fns["f"], fns["path"], fns["running"]
        n_tail = 3 if problem.single_swing else 1
        w = ca.SX.sym("w", npt * (nx + nu) + n_tail)
        p = ca.SX.sym("p", N + 2)
        TL, sn = p[0], p[1:]
        tf = w[npt * (nx + nu)]
        X = [w[i * (nx + nu): i * (nx + nu) + nx] for i in range(npt)]
        U = [w[i * (nx + nu) + nx: (i + 1) * (nx + nu)] for i in range(npt)]
        nodes = mesh_nodes(N, self.tail_phase, self.tail_share)
        s = [None] * npt
        for k in range(N + 1):
            s[2 * k] = sn[k]
        for k in range(N):
            s[2 * k + 1] = 0.5 * (sn[k] + sn[k + 1])
        F = [f(X[i], U[i], s[i], tf) for i in range(npt)]
        L = [running(X[i], U[i], s[i], tf) for i in range(npt)]
        g_col, g_path = [], []
        J = 0
        for k in range(N):
            a, m, b = 2 * k, 2 * k + 1, 2 * k + 2
            h = tf * (sn[k + 1] - sn[k])
            g_col.append(X[m] - 0.5 * (X[a] + X[b]) - h / 8 * (F[a] - F[b]))
            g_col.append(X[b] - X[a] - h / 6 * (F[a] + 4 * F[m] + F[b]))
            J += h / 6 * (L[a] + 4 * L[m] + L[b])
        for i in range(npt):
            g_path.append(path(X[i], U[i], s[i], tf))
        J += problem.step_time_cost(tf)
        if problem.rate_weight:
            # input rate, node to node: exact for piecewise-linear inputs
            scale = problem.input_scale()
            for k in range(N):
                h = tf * (sn[k + 1] - sn[k])
                J += problem.rate_weight * ca.sumsqr((U[2 * k + 2] - U[2 * k]) / scale) / h
        g_bnd, strike = problem.boundary(X[0], X[-1], tf, TL)
        plo, phi = problem.path_bounds()
        blocks = [("collocation", ca.vertcat(*g_col), np.zeros(2 * N * nx), np.zeros(2 * N * nx)),
                  ("path", ca.vertcat(*g_path), np.tile(plo, npt), np.tile(phi, npt)),
                  ("boundary", g_bnd, np.zeros(g_bnd.shape[0]), np.zeros(g_bnd.shape[0]))]
        if self.controls == "linear":
            g_lin = ca.vertcat(*[U[2 * k + 1] - 0.5 * (U[2 * k] + U[2 * k + 2]) for k in range(N)])
            blocks.append(("controls", g_lin, np.zeros(N * nu), np.zeros(N * nu)))
        if problem.valid_strikes:
            lo = problem.strike_bounds()
            blocks.append(("strike", strike, lo, np.full(lo.size, np.inf)))
        if problem.single_swing:
            # the swing foot (if at all) moves back until s_a, forward until s_r, then (if at all)
            # back again: v_sw (s - s_a) (s_r - s) >= -SWING_RELAXATION, and s_a <= s_r
            s_a, s_r = w[-2], w[-1]
            foot = fns["foot"]
            g_sw = ca.vertcat(*[foot(X[i], U[i], s[i], tf)[1] * (s[i] - s_a) * (s_r - s[i]) for i in range(npt)],
                              s_r - s_a)
            blocks.append(("swing", g_sw, np.r_[np.full(npt, -SWING_RELAXATION), 0.0], np.full(npt + 1, np.inf)))
        g_all, lbg, ubg, g_blocks, start = [], [], [], {}, 0
        for name, expr, lo, hi in blocks:
            g_all.append(expr)
            lbg.append(lo)
            ubg.append(hi)
            g_blocks[name] = slice(start, start + expr.shape[0])
            start += expr.shape[0]
        xlo, xhi = problem.state_bounds()
        ulo, uhi = problem.control_bounds()
        tlo, thi = problem.t_f_bounds()
        tail_lo, tail_hi = [tlo], [thi]
        if problem.single_swing:
            rlo, rhi = problem.swing_bounds()
            tail_lo += [rlo, rlo]
            tail_hi += [rhi, rhi]
        lbx = np.concatenate([np.tile(np.concatenate([xlo, ulo]), npt), tail_lo])
        ubx = np.concatenate([np.tile(np.concatenate([xhi, uhi]), npt), tail_hi])
        nlp = {"x": w, "p": p, "f": J, "g": ca.vertcat(*g_all)}
        return Transcription(problem, N, nlp, lbx, ubx, np.concatenate(lbg), np.concatenate(ubg), g_blocks,
                             nodes)
