"""Answers for step lengths without a coupled gait: how much stronger the actuator would have to be.

The coupled walker has no path to deviate from; what a tray designer can change is the
actuator. So the elastic problem frees one limit and minimises it:

* with the hip torque as an input (``solve-gait --tray``): ``tilt_motor_factor_needed``,
  the smallest factor on the tilt motor's peak and rated torque for which a gait exists
  (1.3: a motor with 30 % more torque; below 1: the gait needs less than the motor has, and
  the plain solve missed it). The factor scales the torque limits only: the supply-voltage
  limit ``|R i + k_t N phidot| <= k_t omega_0`` (and so the torque available at speed) stays
  the nominal motor's, so when it is among the active constraints a motor "that much
  stronger" in torque alone need not walk (the answer's notes say so);
* with passive legs (``--hip-torque none``): ``hip_torque_needed`` (N m), the smallest bound
  on the hip torque for which a gait exists.

As for solve-gait's elastic answer, Ipopt finds a local minimum (an upper bound), and the
answer is checked: the gait problem with the limit at 1.01 times the answer is solved
again with its usual objective, checks and mesh refinement, and must pass them. The
constraints active at the elastic answer say what else stands in the way.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Sequence

import numpy as np

from coretray_cli.gait.elastic import VERIFY_FACTOR, checked, solve_from
from coretray_cli.gait.refine import MeshRefinement
from coretray_cli.gait.solver import GaitSolution, GaitSolver

#: What the elastic answer measures, by the problem's mode: (name, unit, description).
QUANTITIES = {
    "motor": ("tilt_motor_factor_needed", "1",
              "smallest factor on the tilt motor's peak and rated torque (not its supply voltage) for which "
              "a checked gait exists (local: an upper bound)"),
    "hip": ("hip_torque_needed", "N m",
            "smallest bound on the hip torque(s) for which a checked gait exists (local: an upper bound)"),
}


@dataclass
class CoupledElasticAnswer:
    """The elastic answer to one step length: ``value`` of ``quantity`` (``unit``), the constraints
    active there, and the checked gait at ``VERIFY_FACTOR`` times it (``gait``, ``verified``)."""

    TL: float
    value: float
    quantity: str
    unit: str
    active: list
    verified: bool
    elastic: GaitSolution
    gait: GaitSolution | None = None
    solve_time_s: float = 0.0
    notes: list = field(default_factory=list)
    exact: bool = False      # as ElasticAnswer's: the coupled walker has no path to solve on

    @property
    def found(self) -> bool:
        return bool(self.elastic.feasible and np.isfinite(self.value))

    @property
    def ps_deviation_needed(self) -> float:
        """Not a path deviation: NaN (the coupled walker follows no path)."""
        return float("nan")


def voltage_note(mode: str, active: Sequence[str]) -> list[str]:
    """A note for the motor's elastic answer (``mode`` "motor") whose ``active`` constraints include the tilt
    motor's supply voltage, which the factor does not scale; else none."""
    if mode != "motor" or not any("tilt motor supply voltage" in a for a in active):
        return []
    return ["the tilt motor's supply voltage is an active constraint: the factor scales the peak and rated "
            "torque only, so a motor with that much more torque at the same voltage and speed need not walk"]


class CoupledElasticSolver:
    """The elastic problem of the coupled gait ``problem`` and its check, transcribed by ``method``, the
    check refined by ``refinement`` (NLPs built once per mesh size)."""

    def __init__(self, problem, method, refinement: MeshRefinement | None):
        self.problem = problem
        self.refinement = refinement
        self.mode = "hip" if problem.hip_torque == "none" else "motor"
        self.quantity, self.unit, self.meaning = QUANTITIES[self.mode]
        check = replace(problem, hip_torque="bounded", model=problem.model) if self.mode == "hip" else problem
        self.elastic = GaitSolver(replace(check, elastic=self.mode, model=problem.model), method=method)
        self.check = GaitSolver(check, method=method, refinement=refinement)

    @property
    def build_time_s(self) -> float:
        return self.elastic.build_time_s + self.check.build_time_s

    def answer(self, TL: float, start: GaitSolution | None, exact: None = None) -> CoupledElasticAnswer:
        """The elastic answer for ``TL`` (m), started from ``start`` (a neighbour's gait or the failed
        answer; None: the problem's guess). ``exact`` is :meth:`ElasticSolver.answer`'s: the coupled
        walker follows no path to solve on, so it is always None."""
        el = self.elastic
        sol = solve_from(el, TL, start, lambda tr: map_coupled(start, self.problem, tr))
        elapsed = sol.solve_time_s
        if not sol.feasible:
            return CoupledElasticAnswer(TL, float("nan"), self.quantity, self.unit, [], False, sol, None, elapsed,
                                        [f"the elastic problem did not converge ({sol.solver_status})"])
        value = float(sol.eps)
        tr = el.cache.on_mesh(sol.nodes)
        active = [a for a in tr.active_constraints(sol.w, sol.g, sol.lam_x, sol.lam_g)
                  if not a.startswith(("eps ", "tilt torque <= eps", "-tilt torque <= eps", "hip torque bound"))]
        gait = self.verify(TL, sol, VERIFY_FACTOR * value)
        elapsed += gait.solve_time_s
        ok = checked(gait, self.refinement)
        notes = [] if ok else [f"the check at {VERIFY_FACTOR:g} x the answer gave "
                               + ("no gait" if not gait.feasible else "a gait that fails a check")]
        notes += voltage_note(self.mode, active)
        return CoupledElasticAnswer(TL, value, self.quantity, self.unit, active, ok, sol, gait, elapsed, notes)

    def verify(self, TL: float, el: GaitSolution, limit: float) -> GaitSolution:
        """The gait problem at ``TL`` (m) with its limit at ``limit`` (motor factor, or hip bound in N m),
        from the elastic answer ``el`` (refined, checked)."""
        cs, prob = self.check, self.check.problem
        kw = {"motor_factor": limit} if self.mode == "motor" else {"hip_bound": limit}
        cs.adjust = lambda tr: prob.with_limits(tr, **kw)
        try:
            tr = cs.cache.on_mesh(el.nodes)
            sol = cs.solve_refined(tr, TL, map_coupled(el, self.elastic.problem, tr))
        finally:
            cs.adjust = None
        sol.eps = limit
        return sol


def map_coupled(sol: GaitSolution, source, tr) -> np.ndarray:
    """Decision vector of ``tr`` (a coupled problem on the same mesh size) from the solution ``sol`` of the
    coupled problem ``source`` (another formulation): states, the model's inputs, accelerations,
    t_f and the extras by name (``eps`` from what the solution needs: its motor factor or its
    largest hip torque)."""
    target = tr.problem
    K, n_pts = target.K, tr.n_points
    if sol.x.shape[0] != K * n_pts:
        raise ValueError("the solution is on another mesh size")
    X = sol.x.reshape(K, n_pts, -1)
    um = sol.u                                     # the model's inputs [hip torque(s), tau]
    cols = [um[:, : target.n_hip]] if target.n_hip else []
    cols.append(um[:, -1:])
    if target.slack:
        P = target.motor.electrical_power(um[:, -1], sol.x[:, target.nq + target.model.phi_index])
        cols.append(np.maximum(P, 0.0)[:, None])
    U = np.hstack(cols).reshape(K, n_pts, -1)
    A = sol.qdd.reshape(K, n_pts, -1)
    motor = target.motor
    rms = float(np.sqrt(np.mean(um[:, -1] ** 2)))
    values = {"eps": max(float(np.abs(um[:, -1]).max()) / motor.peak_tray_torque, rms / motor.rated_tray_torque)
              if target.elastic == "motor" else float(np.abs(um[:, :-1]).max(initial=0.0))}
    names = [ex.name for ex in source.extras]
    if names and sol.w is not None:
        values.update({n: float(v) for n, v in zip(names, sol.w[-len(names):]) if n != "eps"})
    e = tr.extras_guess()
    for i, ex in enumerate(target.extras):
        if ex.name in values and np.isfinite(values[ex.name]):
            e[i] = values[ex.name]
    return np.clip(tr.pack(X, U, sol.t_f, e, A), tr.lbx, tr.ubx)


def map_coupled_duals(sol: GaitSolution, source_tr, tr) -> tuple[np.ndarray, np.ndarray]:
    """Multipliers of ``tr`` (a coupled problem on the same mesh as ``source_tr``) from those of the
    solution ``sol`` of ``source_tr``'s problem (another formulation, e.g. the design with its tray
    geometry free): the bounds of the points and t_f as they are, of the extras by name; the
    constraint blocks by name and step, row by row where the rows' names agree (the design's
    geometry rows and its hip-effort cap have no counterpart); what has none starts at 0."""
    src, tgt = source_tr.problem, tr.problem
    if source_tr.n_body != tr.n_body or sol.lam_x is None or sol.lam_g is None:
        raise ValueError("the solution is on another mesh, or has no multipliers")
    nb_s, nb_t = source_tr.n_body + 1, tr.n_body + 1
    lam_x = np.zeros(tr.lbx.size)
    lam_x[:nb_t] = sol.lam_x[:nb_s]
    names = [ex.name for ex in src.extras]
    for i, ex in enumerate(tgt.extras):
        if ex.name in names:
            lam_x[nb_t + i] = sol.lam_x[nb_s + names.index(ex.name)]
    lam_g = np.zeros(tr.lbg.size)
    blocks = {(b.name, b.step): b for b in source_tr.blocks}
    for b in tr.blocks:
        s = blocks.get((b.name, b.step))
        if s is None:
            continue
        n, m = b.rows.stop - b.rows.start, s.rows.stop - s.rows.start
        for j in range(min(n, m)):
            if n == m or (j < len(b.row_names) and j < len(s.row_names) and b.row_names[j] == s.row_names[j]):
                lam_g[b.rows.start + j] = sol.lam_g[s.rows.start + j]
    return lam_x, lam_g

