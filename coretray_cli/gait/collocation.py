"""Hermite–Simpson direct collocation of a :class:`~coretray_cli.gait.problem.GaitProblem`.

The how, kept apart from the what. On ``N`` intervals of the normalised phase
``s in [0, 1]`` (``h = t_f / N`` in time) the states and inputs are decision
variables at the nodes and at the interval midpoints (separated form, inputs
piecewise quadratic). Per interval::

    x_m     = (x_k + x_{k+1}) / 2 + h / 8 (f_k - f_{k+1})          (Hermite interpolant)
    x_{k+1} = x_k + h / 6 (f_k + 4 f_m + f_{k+1})                   (Simpson quadrature)

a 4th-order method (local error O(h^5)). Path constraints hold at all 2N + 1
points, the objective is integrated by Simpson's rule, the step length TL is an
NLP parameter (one NLP for a whole sweep) and Ipopt gets the exact Hessian of the
Lagrangian from casadi's automatic differentiation.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from coretray_cli.gait.problem import GaitProblem

#: Default mesh: the smallest N (of 50, 64, 80) whose local defect stays below 1e-3 over the
#: whole sweep 0.01 <= TL <= 0.45 with a sample-like PS (N = 50: 37 of 45 step lengths).
DEFAULT_INTERVALS = 64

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
#: Extra options of a warm start from a neighbouring solution (primal and dual); near
#: the answer the adaptive barrier update takes 2-3x fewer iterations than the monotone one.
WARM_OPTIONS = {
    "ipopt.mu_strategy": "adaptive",
    "ipopt.warm_start_init_point": "yes",
    "ipopt.warm_start_bound_push": 1e-8,
    "ipopt.warm_start_bound_frac": 1e-8,
    "ipopt.warm_start_slack_bound_push": 1e-8,
    "ipopt.warm_start_slack_bound_frac": 1e-8,
    "ipopt.warm_start_mult_bound_push": 1e-8,
    "ipopt.mu_init": 1e-6,
}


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

    @property
    def n_points(self) -> int:
        return 2 * self.n_intervals + 1

    @property
    def phase(self) -> np.ndarray:
        """Normalised phase of the collocation points (nodes and midpoints)."""
        return np.linspace(0.0, 1.0, self.n_points)

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """``(X (2N+1, nx), U (2N+1, nu), t_f)`` from the decision vector."""
        w = np.asarray(w, float).ravel()
        nx, nu = self.problem.nx, self.problem.nu
        body = w[:-1].reshape(self.n_points, nx + nu)
        return body[:, :nx].copy(), body[:, nx:].copy(), float(w[-1])

    def pack(self, X: np.ndarray, U: np.ndarray, t_f: float) -> np.ndarray:
        """Decision vector from states, inputs at the 2N + 1 points and the step time."""
        return np.concatenate([np.hstack([X, U]).ravel(), [t_f]])

    def initial_guess(self) -> np.ndarray:
        """Straight line between the paper's x(0) and x(t_f), zero inputs."""
        x0, xf, tf = self.problem.initial_guess()
        s = self.phase[:, None]
        X6 = (1 - s) * x0 + s * xf
        X = self.problem.reduce_state(X6)
        U = np.zeros((self.n_points, self.problem.nu))
        return np.clip(self.pack(X, U, tf), self.lbx, self.ubx)

    def solver(self, warm: bool = False, extra: dict | None = None) -> ca.Function:
        """An Ipopt solver of this NLP (``warm`` uses the warm-start options)."""
        opts = dict(IPOPT_OPTIONS)
        if warm:
            opts.update(WARM_OPTIONS)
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
    """Hermite–Simpson (separated) collocation on ``n_intervals`` equal intervals."""

    n_intervals: int = DEFAULT_INTERVALS

    def transcribe(self, problem: GaitProblem) -> Transcription:
        """Build the NLP ``min J(w; TL) s.t. g(w; TL) in [lbg, ubg], w in [lbx, ubx]``."""
        N = self.n_intervals
        if N < 2:
            raise ValueError("at least 2 intervals")
        nx, nu = problem.nx, problem.nu
        npt = 2 * N + 1
        fns = problem.functions
        f, path, running = fns["f"], fns["path"], fns["running"]
        w = ca.SX.sym("w", npt * (nx + nu) + 1)
        TL = ca.SX.sym("TL")
        tf = w[-1]
        X = [w[i * (nx + nu): i * (nx + nu) + nx] for i in range(npt)]
        U = [w[i * (nx + nu) + nx: (i + 1) * (nx + nu)] for i in range(npt)]
        s = np.linspace(0.0, 1.0, npt)
        F = [f(X[i], U[i], s[i], tf) for i in range(npt)]
        L = [running(X[i], U[i], s[i], tf) for i in range(npt)]
        h = tf / N
        g_col, g_path = [], []
        J = 0
        for k in range(N):
            a, m, b = 2 * k, 2 * k + 1, 2 * k + 2
            g_col.append(X[m] - 0.5 * (X[a] + X[b]) - h / 8 * (F[a] - F[b]))
            g_col.append(X[b] - X[a] - h / 6 * (F[a] + 4 * F[m] + F[b]))
            J += h / 6 * (L[a] + 4 * L[m] + L[b])
        for i in range(npt):
            g_path.append(path(X[i], U[i], s[i], tf))
        g_bnd, strike = problem.boundary(X[0], X[-1], tf, TL)
        plo, phi = problem.path_bounds()
        blocks = [("collocation", ca.vertcat(*g_col), np.zeros(2 * N * nx), np.zeros(2 * N * nx)),
                  ("path", ca.vertcat(*g_path), np.tile(plo, npt), np.tile(phi, npt)),
                  ("boundary", g_bnd, np.zeros(g_bnd.shape[0]), np.zeros(g_bnd.shape[0]))]
        if problem.valid_strikes:
            lo = problem.strike_bounds()
            blocks.append(("strike", strike, lo, np.full(lo.size, np.inf)))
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
        lbx = np.concatenate([np.tile(np.concatenate([xlo, ulo]), npt), [tlo]])
        ubx = np.concatenate([np.tile(np.concatenate([xhi, uhi]), npt), [thi]])
        nlp = {"x": w, "p": TL, "f": J, "g": ca.vertcat(*g_all)}
        return Transcription(problem, N, nlp, lbx, ubx, np.concatenate(lbg), np.concatenate(ubg), g_blocks)
