"""The NLPs of one gait problem and their Ipopt instances, built once and reused.

A sweep solves many step lengths and, after mesh refinement, a few mesh sizes. Every
size ``N`` has one transcription (TL and the node phases are NLP parameters) and up to
five Ipopt instances (the modes of :data:`MODES`: cold, the two tries of a warm start, a
restart, a refinement re-solve); the
derivatives casadi generates for the first instance of a size (exact Hessian of the
Lagrangian, constraint Jacobian, gradient) are handed to the others, so each is
generated once per size.
"""

from __future__ import annotations

import time
from dataclasses import replace

from coretray_cli.gait.collocation import HermiteSimpson, Transcription
from coretray_cli.gait.problem import GaitProblem

#: Ipopt options of a re-solve on a refined mesh from an interpolated answer (primal only):
#: a small initial barrier keeps Ipopt near the interpolated point.
REFINE_OPTIONS = {"ipopt.mu_init": 1e-4, "ipopt.bound_push": 1e-6, "ipopt.bound_frac": 1e-6,
                  "ipopt.mu_strategy": "adaptive"}
#: Ipopt options of a cold start: the adaptive barrier update. From a straight-line guess the
#: monotone update crawled for 1000 iterations where the adaptive one converges in 20-400
#: (the torso model at TL = 0.3 m on 32 intervals: 21 against > 500).
#: Capped at 500 iterations: none of the cold solves that converged on the sample PS took more
#: than 430, and a start that fails is followed by the next one.
COLD_OPTIONS = {"ipopt.mu_strategy": "adaptive", "ipopt.max_iter": 500}
#: Ipopt options of the third try of a warm start: the neighbour's primal point, the adaptive
#: barrier from afresh, at most 200 iterations (the answers it found took 20-150).
RESTART_OPTIONS = {"ipopt.mu_strategy": "adaptive", "ipopt.max_iter": 200}
#: Solver modes: a cold start, the tries of a warm start (primal and dual; then the primal point
#: with a fresh barrier), a refinement re-solve.
MODES = ("cold", "fast", "warm", "restart", "refine")


class NLPCache:
    """Transcriptions of ``problem`` by ``method``, by number of intervals, and Ipopt instances by
    (intervals, mode).

    ``build_time_s`` accumulates the time spent building them (s).
    """

    def __init__(self, problem: GaitProblem, method: HermiteSimpson):
        self.problem = problem
        self.method = method
        self.build_time_s = 0.0
        self._nlps: dict[int, Transcription] = {}
        self._solvers: dict[tuple[int, str], object] = {}
        self._derivatives: dict[int, dict] = {}

    def transcription(self, n_intervals: int) -> Transcription:
        """The transcription on ``n_intervals`` equal intervals (built on first use)."""
        if n_intervals not in self._nlps:
            t0 = time.perf_counter()
            self._nlps[n_intervals] = replace(self.method, n_intervals=n_intervals).transcribe(self.problem)
            self.build_time_s += time.perf_counter() - t0
        return self._nlps[n_intervals]

    def on_mesh(self, nodes) -> Transcription:
        """The transcription on node phases ``nodes``."""
        return self.transcription(len(nodes) - 1).on_mesh(nodes)

    def solver(self, n_intervals: int, mode: str):
        """Ipopt instance of the NLP on ``n_intervals`` for ``mode`` (:data:`MODES`), built on first use."""
        if mode not in MODES:
            raise ValueError(f"unknown solver mode {mode!r}")
        key = (n_intervals, mode)
        if key not in self._solvers:
            tr = self.transcription(n_intervals)
            t0 = time.perf_counter()
            extra = {"refine": REFINE_OPTIONS, "cold": COLD_OPTIONS, "restart": RESTART_OPTIONS}.get(mode, {})
            derivs = self._derivatives.get(n_intervals)
            solver = tr.solver(warm=mode in ("warm", "fast"), fast=mode == "fast", extra={**extra, **(derivs or {})})
            if derivs is None:
                self._derivatives[n_intervals] = {k: solver.get_function(n) for k, n in (
                    ("hess_lag", "nlp_hess_l"), ("jac_g", "nlp_jac_g"), ("grad_f", "nlp_grad_f"))}
            self._solvers[key] = solver
            self.build_time_s += time.perf_counter() - t0
        return self._solvers[key]

    @property
    def sizes(self) -> list[int]:
        """Numbers of intervals whose NLP has been built."""
        return sorted(self._nlps)
