"""``coretray design``: the tray that makes the walker walk, and the checks of that answer.

For each row of the design table (a step length TL and a step time) :func:`design_row`

1. solves the coupled gait of the **template** tray (the tray config as given): the
   baseline the design must not be worse than;
2. solves the **design** problem: the same coupled gait with the tray's geometry free within
   its bounds (:class:`~coretray_cli.coupled.problem.DesignBounds`: R, alpha(theta) as a
   cosine series, the mount offset), started from the template's gait, with the hip's effort
   held at or below the template's;
3. solves the **locked-ball** baseline: the same walker with the ball locked at the hip (the
   same total mass, objective, TL and step time): the hip's effort with no tray at all;
4. **re-solves** the coupled gait with the designed tray fixed (from its own config): the
   answer must agree (t_f and the hip's effort within :data:`RESOLVE_TOL`, phi(t) and theta(t)
   within :data:`RESOLVE_ANGLE_TOL`);
5. plays the designed tilt on the fixed **bench** (``simulate-tray``'s model): the path the
   hardware would show before it is mounted (shown for comparison, not accepted against).

With passive legs (``hip_torque="none"``) a design row without a gait gets the elastic
answer: the smallest hip torque bound for which a designed tray gives a gait, and that design.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Callable, Sequence

import casadi as ca
import numpy as np

from coretray_cli.config.biped import BipedConfig
from coretray_cli.config.tray import TrayConfig
from coretray_cli.coupled.bench import bench_run, designed_tray, tilt_profile
from coretray_cli.coupled.elastic import CoupledElasticSolver, map_coupled, map_coupled_duals
from coretray_cli.coupled.problem import CoupledGaitProblem, DesignBounds
from coretray_cli.coupled.result import gait_outputs, simpson
from coretray_cli.gait.collocation import HermiteSimpson
from coretray_cli.gait.elastic import checked
from coretray_cli.gait.problem import GaitProblem, Timing
from coretray_cli.gait.refine import MeshRefinement
from coretray_cli.gait.solver import GaitSolution, GaitSolver, or_else, unpack_solution

#: Agreement of the re-solve with the designed tray fixed: relative difference of t_f and of the hip's
#: effort (the latter with the absolute floor :data:`RESOLVE_EFFORT_FLOOR`).
RESOLVE_TOL = 0.01
#: Absolute floor (N^2 m^2 s) of the hip-effort agreement (designs take the effort down to ~1e-6).
RESOLVE_EFFORT_FLOOR = 1e-7
#: Agreement of the re-solve's tilt phi(t) and ball angle theta(t): max abs difference (rad) over the step.
RESOLVE_ANGLE_TOL = 0.01
#: Steps of the written tilt profile.
PROFILE_STEPS = 4
#: Relative slack of the design's cap on the hip effort (the template's).
CAP_SLACK = 1e-6
#: Mesh (intervals) on which the locked-ball baseline's warm starts are solved first.
LOCKED_COARSE = 16


@dataclass(frozen=True)
class LockedBallProblem(GaitProblem):
    """The walker with the ball locked at the hip: the biped's ``M_t`` is the pelvis mass plus the
    ball, held at mount offset 0 (solve-gait's ``--ps none``). Its ``effort`` counts the hip
    torque(s) only (the rail force that holds the ball at the hip, the last input u2, is structure,
    not actuation)."""

    def _running(self, u, uf):
        """Integrand of the objective at inputs ``u`` (hip torque(s), then the rail force u2; ``uf``
        the full inputs): for "effort" the squared hip torque(s) only."""
        if self.objective_name == "effort":
            return ca.sumsqr(u[: self.nu - 1])
        return super()._running(u, uf)


def locked_ball_problem(cfg: BipedConfig, tray: TrayConfig, pelvis: str | None, step_time) -> LockedBallProblem:
    """The locked-ball baseline of the coupled problem of biped ``cfg`` and ``tray``: ``M_t`` the pelvis
    mass plus the ball at mount offset 0, the same ``pelvis`` model and ``step_time`` (s or "free")."""
    locked = cfg.model_copy(update={"M_t": cfg.pelvis_mass + tray.ball.mass, "mount_offset": 0.0})
    return LockedBallProblem(locked, None, pelvis=pelvis, objective="effort",
                             timing=Timing(step_time=step_time, phase="free"))


@dataclass
class DesignRow:
    """One row of the design table: the gaits, the designed tray and its checks (SI)."""

    TL: float
    step_time: str | float
    template: GaitSolution | None
    gait: GaitSolution | None
    tray: TrayConfig | None
    resolve: GaitSolution | None = None
    locked: GaitSolution | None = None
    bench: object = None
    profile: tuple = ()
    elastic: object = None
    outputs: dict = field(default_factory=dict)
    template_outputs: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    solve_time_s: float = 0.0

    @property
    def found(self) -> bool:
        return self.gait is not None and self.gait.feasible

    def summary(self, refinement: MeshRefinement | None, design_problem) -> dict:
        """The row's line of the design table (``refinement``: the defect tolerance of its checks;
        ``design_problem``: the problem it was solved as, unused beyond the record)."""
        g, o = self.gait, self.outputs
        nan = float("nan")
        row = dict(TL=self.TL, step_time=self.step_time if isinstance(self.step_time, float) else nan,
                   valid=bool(self.valid(refinement)), t_f=g.t_f if g is not None else nan)
        d = o.get("design")
        row.update(R=d.R if d else nan, mount=d.mount if d else nan,
                   alpha_min_deg=o.get("alpha_min_deg", nan), alpha_max_deg=o.get("alpha_max_deg", nan))
        hip = o.get("hip_effort", nan)
        row.update(hip_effort=hip, template_hip_effort=self.template_outputs.get("hip_effort", nan),
                   locked_hip_effort=self.locked_hip_effort)
        row["ratio_to_locked"] = hip / self.locked_hip_effort if self.locked_hip_effort > 0 else nan
        m = o.get("motor", {})
        row.update(theta_min_deg=float(np.degrees(o["theta"].min())) if "theta" in o else nan,
                   theta_max_deg=float(np.degrees(o["theta"].max())) if "theta" in o else nan,
                   tilt_work=o.get("tilt_work", nan), peak_tilt_torque=m.get("peak_torque", nan),
                   rms_tilt_torque=m.get("rms_torque", nan), peak_tilt_rate=m.get("peak_tilt_rate", nan),
                   mean_electrical_power=m.get("mean_power_drawn", nan),
                   resolve_t_f=self.resolve.t_f if self.resolve is not None else nan,
                   resolve_agrees=bool(self.resolve_agrees),
                   hip_torque_needed=self.elastic.value if self.elastic is not None else nan)
        return row

    @property
    def locked_hip_effort(self) -> float:
        if self.locked is None or not self.locked.physically_valid:
            return float("nan")
        return simpson(self.locked.time, np.sum(self.locked.u[:, :-1] ** 2, axis=1), self.locked.step)

    def resolve_differences(self) -> dict | None:
        """How the re-solve with the designed tray fixed differs from the designed gait: ``t_f`` (relative),
        ``hip_effort`` (N^2 m^2 s, absolute), ``phi`` and ``theta`` (rad, max abs over the step, the re-solve
        interpolated at the design's phases); None without both gaits."""
        r, g = self.resolve, self.gait
        if r is None or not r.feasible or g is None:
            return None
        prob = getattr(self, "design_problem", None)
        nq = g.x.shape[1] // 2
        i_th, i_ph = (prob.model.theta_index, prob.model.phi_index) if prob is not None else (nq - 2, nq - 1)
        a, b = np.flatnonzero(g.step == 0), np.flatnonzero(r.step == 0)
        sa, sb = g.time[a] / g.t_f, r.time[b] / r.t_f
        diff = {k: float(np.max(np.abs(np.interp(sa, sb, r.x[b, i]) - g.x[a, i]))) for k, i in
                (("theta", i_th), ("phi", i_ph))}
        effort = [simpson(s.time, np.sum(s.u[:, :-1] ** 2, axis=1), s.step) for s in (g, r)]
        diff.update(t_f=abs(r.t_f - g.t_f) / g.t_f, hip_effort=abs(effort[1] - effort[0]),
                    hip_effort_allowed=max(RESOLVE_TOL * effort[0], RESOLVE_EFFORT_FLOOR))
        return diff

    @property
    def resolve_agrees(self) -> bool:
        """The re-solve agrees with the design: t_f and the hip's effort within :data:`RESOLVE_TOL` (the
        effort with the floor :data:`RESOLVE_EFFORT_FLOOR`), phi(t) and theta(t) within
        :data:`RESOLVE_ANGLE_TOL`."""
        d = self.resolve_differences()
        if d is None:
            return False
        return bool(d["t_f"] <= RESOLVE_TOL and d["hip_effort"] <= d["hip_effort_allowed"]
                    and d["phi"] <= RESOLVE_ANGLE_TOL and d["theta"] <= RESOLVE_ANGLE_TOL)

    def valid(self, refinement: MeshRefinement | None) -> bool:
        """The designed gait passes every check (strikes, one swing, the defect within the tolerance of
        ``refinement``, the motor's limits)."""
        return bool(checked(self.gait, refinement) and self.outputs.get("motor", {}).get("within_limits", False))


def locked_guess(solver: GaitSolver, sol: GaitSolution, tr=None) -> np.ndarray:
    """A start for the locked-ball problem of ``solver`` on transcription ``tr`` (default the solver's
    mesh): the coupled gait ``sol``'s leg motion and hip torque(s), interpolated in time; the rail force
    (the last input, N) starts at 0 (the coupled gait's last input is the tilt torque, N m)."""
    tr = tr or solver.tr
    prob = tr.problem
    first = np.flatnonzero(sol.step == 0)
    t, x, u = sol.time[first], sol.x[first], sol.u[first]
    nq_c = x.shape[1] // 2
    tt = tr.phase * sol.t_f
    legs = prob.legs
    X = np.column_stack([np.interp(tt, t, x[:, i]) for i in legs] + [np.interp(tt, t, x[:, nq_c + i]) for i in legs])
    U = np.column_stack([np.interp(tt, t, u[:, j]) for j in range(prob.nu - 1)] + [np.zeros_like(tt)])
    return np.clip(tr.pack(X[None], U[None], sol.t_f, tr.extras_guess()), tr.lbx, tr.ubx)


def _solve(solver: GaitSolver, TL: float, start: tuple | None) -> GaitSolution:
    """Solve warm from ``(solution, its problem)`` mapped onto this problem (refined), else cold."""
    sol = None
    if start is not None and start[0] is not None and start[0].feasible:
        first = start[0].starting
        tr = solver.cache.on_mesh(first.nodes)
        sol = solver.solve_on(tr, TL, "refine", map_coupled(first, start[1], tr))
        if sol.feasible:
            sol = solver.refined(sol)
    return or_else(sol, lambda: solver.solve(TL))


def _resolve(solver: GaitSolver, TL: float, gait: GaitSolution, prob, source_tr) -> GaitSolution:
    """The re-solve of ``solver``'s problem (the designed tray fixed) started at the design ``gait`` itself:
    on its own mesh, with its multipliers (``prob`` the design's problem, ``source_tr`` its transcription
    there; None: no multipliers), as a warm start (a small barrier, adaptive then monotone); refined;
    else as :func:`_solve` from the design.

    The design's optimum is one of the fixed problem's (its geometry held where the design left it), but
    from the primal point alone (a fresh barrier and no multipliers) Ipopt can leave it for another
    local optimum: TL 0.3 m at 0.9 s, 32 intervals, went from the design's objective 3.29e-3 to 1.28e-2
    in 148 iterations; with the multipliers it stays in one."""
    sol = None
    if source_tr is not None and gait.feasible and gait.lam_x is not None and gait.lam_g is not None:
        tr = solver.cache.on_mesh(gait.nodes)
        x0 = map_coupled(gait, prob, tr)
        lam_x, lam_g = map_coupled_duals(gait, source_tr, tr)
        sol = solver.solve_warm_on(tr, TL, x0, lam_x, lam_g)
        if sol.feasible:
            sol = solver.refined(sol)
    return or_else(sol, lambda: _solve(solver, TL, (gait, prob)))


def alpha_range_deg(problem, design) -> tuple[float, float]:
    """min and max of alpha(theta) (deg) of the tray vector of ``design`` over the theta range of
    ``problem``'s tray."""
    th = np.linspace(*problem.tray.tray.theta_limits, 401)
    p = design.vector()
    a = np.array([float(problem.model.alpha(t, p)) for t in th])
    return float(np.degrees(a.min())), float(np.degrees(a.max()))


class Designer:
    """The solvers of one design run (NLPs built once per problem and mesh size).

    ``cfg`` biped config, ``tray`` template tray config, ``free`` the tray parameters designed,
    ``bounds`` their :class:`~coretray_cli.coupled.problem.DesignBounds`, ``objective``,
    ``hip_torque`` ("bounded" | "none"), ``pelvis`` model, ``n_intervals`` per step,
    ``refinement`` of every gait, ``locked_baseline``: also solve the ball locked at the hip.
    """

    def __init__(self, cfg: BipedConfig, tray: TrayConfig, *, free: Sequence[str], bounds: DesignBounds,
                 objective: str = "effort", hip_torque: str = "bounded", pelvis: str | None = None,
                 n_intervals: int = 32, refinement: MeshRefinement | None = MeshRefinement(),
                 locked_baseline: bool = True):
        self.cfg, self.tray = cfg, tray
        self.free, self.bounds = frozenset(free), bounds
        self.objective, self.hip_torque, self.pelvis = objective, hip_torque, pelvis
        self.method = HermiteSimpson(n_intervals)
        self.refinement = refinement
        self.locked_baseline = locked_baseline
        self._solvers: dict = {}

    def solver(self, key, make: Callable[[], object]) -> GaitSolver:
        if key not in self._solvers:
            self._solvers[key] = GaitSolver(make(), method=self.method, refinement=self.refinement)
        return self._solvers[key]

    @property
    def build_time_s(self) -> float:
        return sum(s.build_time_s for s in self._solvers.values() if hasattr(s, "build_time_s"))

    def problem(self, step_time, **kw) -> CoupledGaitProblem:
        return CoupledGaitProblem(self.cfg, self.tray, pelvis=self.pelvis, objective=self.objective,
                                  step_time=step_time, hip_torque=self.hip_torque, **kw)

    def row(self, TL: float, step_time) -> DesignRow:
        """One design row at step length ``TL`` (m) and ``step_time`` (s or "free"; module docstring)."""
        t0 = time.perf_counter()
        notes = []
        tmpl_solver = self.solver(("template", step_time), lambda: self.problem(step_time))
        tmpl_prob = tmpl_solver.problem
        template = tmpl_solver.solve(TL)
        tmpl_out = gait_outputs(tmpl_prob, template) if template.feasible else {}
        if not checked(template, self.refinement):
            notes.append(f"the template tray has no checked gait here ({template.solver_status})")
        start = (template, tmpl_prob) if template.feasible else None
        gait = None
        if template.feasible and self.hip_torque == "bounded":
            # the cap enters the NLP through a bound only: one build per step time, the bound set per row
            cap = tmpl_out["hip_effort"] * (1 + CAP_SLACK) + 1e-9
            capped = self.solver(("capped", step_time), lambda: self.problem(
                step_time, free=self.free, bounds=self.bounds, hip_effort_cap=1.0))
            des_prob = capped.problem
            capped.adjust = lambda tr: des_prob.with_limits(tr, hip_effort_cap=cap)
            try:
                gait = _solve(capped, TL, start)
            finally:
                capped.adjust = None
            if not gait.feasible:
                notes.append("no design keeps the hip's effort at the template's; solved without that cap")
                gait = None
        if gait is None:
            des_solver = self.solver(("design", step_time), lambda: self.problem(
                step_time, free=self.free, bounds=self.bounds))
            des_prob = des_solver.problem
            gait = _solve(des_solver, TL, start)
        row = DesignRow(TL, step_time, template, gait if gait.feasible else None, None,
                        template_outputs=tmpl_out, notes=notes)
        row.design_problem = des_prob
        if not checked(gait, self.refinement) and self.hip_torque == "none":
            es = CoupledElasticSolver(des_prob, self.method, self.refinement)
            ans = es.answer(TL, gait if gait.feasible else None)
            row.elastic = ans
            if ans.found and ans.gait is not None and ans.gait.feasible:
                gait = ans.gait
                row.gait = gait
                des_prob = es.check.problem
                row.design_problem = des_prob
                notes.append(f"passive legs admit no designed gait here; with a hip torque of up to "
                             f"{ans.value:.3g} N m one exists ({'verified' if ans.verified else 'not verified'})")
        if row.gait is not None:
            self._finish(row, des_prob, TL, step_time)
        if self.locked_baseline:
            self.locked(row, step_time)
        row.solve_time_s = time.perf_counter() - t0
        return row

    def locked_problem(self, step_time) -> LockedBallProblem:
        """The locked-ball baseline's problem at ``step_time`` (s or "free")."""
        key = ("locked", step_time)
        if key in self._solvers:
            return self._solvers[key].problem
        return locked_ball_problem(self.cfg, self.tray, self.pelvis,
                                   step_time if not isinstance(step_time, str) else "free")

    def locked(self, row: DesignRow, step_time) -> None:
        """The locked-ball baseline of ``row`` at its ``step_time``: the best checked gait of a cold start and of warm starts
        from the template's and the design's leg motions (the NLP is not convex: a tray's gait may
        find a family of gaits, e.g. with a late swing-leg retraction, that the cold start misses)."""
        ls = self.solver(("locked", step_time), lambda: self.locked_problem(step_time))
        best = ls.solve(row.TL)
        meshes = sorted({min(LOCKED_COARSE, ls.tr.n_intervals), ls.tr.n_intervals})
        for src in (row.template, row.gait):
            if src is None or not src.feasible:
                continue
            # as a cold start does: on a coarse mesh first, then carried to the solver's own
            tr = ls.cache.transcription(meshes[0])
            cand = ls.solve_on(tr, row.TL, "refine", locked_guess(ls, src, tr), checks=len(meshes) == 1)
            if cand.feasible and len(meshes) > 1:
                cand = ls.solve_on(ls.tr, row.TL, "refine", tr.interpolate(cand.w, ls.tr))
            if cand.feasible and ls.refinement is not None and ls.refinement.enabled:
                cand = ls.refine(cand)
            if cand.physically_valid and (not best.physically_valid or cand.objective < best.objective):
                best = cand
        row.locked = best
        if not best.physically_valid:
            row.notes.append("the walker with the ball locked at the hip has no checked gait here")

    def _finish(self, row: DesignRow, prob: CoupledGaitProblem, TL: float, step_time) -> None:
        """Outputs, the designed tray's config, the re-solve with it fixed, the tilt profile, the bench run."""
        gait = row.gait
        out = gait_outputs(prob, gait)
        out["alpha_min_deg"], out["alpha_max_deg"] = alpha_range_deg(prob, out["design"])
        row.outputs = out
        row.tray = designed_tray(self.tray, out["design"], name=f"{self.tray.name}-design",
                                 description=f"designed by coretray design for TL = {TL:g} m, step time "
                                             f"{gait.t_f:.3g} s, from {self.tray.name}")
        fixed = CoupledGaitProblem(self.cfg, row.tray, pelvis=self.pelvis, objective=self.objective,
                                   step_time=step_time, hip_torque=prob.hip_torque,
                                   hip_bound=prob.hip_bound if prob.hip_torque == "bounded" else None)
        if row.elastic is not None and row.elastic.found:
            fixed = replace(fixed, hip_bound=row.elastic.gait.eps, model=fixed.model)
        rs = GaitSolver(fixed, method=self.method, refinement=self.refinement)
        source = next((v for v in self._solvers.values() if v.problem is prob), None)
        row.resolve = _resolve(rs, TL, gait, prob, source.cache.on_mesh(gait.nodes) if source is not None else None)
        if not row.resolve_agrees:
            d = row.resolve_differences()
            got = ("it has no gait" if d is None else
                   f"t_f {d['t_f']:.2%}, hip effort {d['hip_effort']:.3g} N^2 m^2 s, phi {d['phi']:.3g} rad, "
                   f"theta {d['theta']:.3g} rad")
            row.notes.append(f"the re-solve with the designed tray fixed does not agree (t_f and hip effort within "
                             f"{RESOLVE_TOL:.0%}, phi and theta within {RESOLVE_ANGLE_TOL:g} rad): {got}")
        nq = prob.nq
        first = np.flatnonzero(gait.step == 0)
        t, phi = gait.time[first], gait.x[first, prob.model.phi_index]
        row.profile = tilt_profile(t, phi, gait.t_f, steps=PROFILE_STEPS)
        th0, thd0 = gait.x[0, prob.model.theta_index], gait.x[0, nq + prob.model.theta_index]
        try:
            row.bench = bench_run(row.tray, *row.profile, th0, thd0)
        except Exception as exc:          # the bench run is a comparison: report, do not fail the design
            row.notes.append(f"bench run failed: {exc}")


@dataclass
class DesignRun:
    """All rows of a design run and how they were found."""

    rows: list
    designer: Designer
    elapsed_s: float
    shared_geometry: bool = False

    def table(self) -> list[dict]:
        return [r.summary(self.designer.refinement, getattr(r, "design_problem", None)) for r in self.rows]


def run_design(cfg: BipedConfig, tray: TrayConfig, tls: Sequence[float], step_times: Sequence, *,
               free: Sequence[str] = ("R", "alpha", "mount"), bounds: DesignBounds = DesignBounds(),
               objective: str = "effort", hip_torque: str = "bounded", pelvis: str | None = None,
               n_intervals: int = 32, refinement: MeshRefinement | None = MeshRefinement(),
               locked_baseline: bool = True, progress: Callable[[int], None] | None = None) -> DesignRun:
    """Design a tray for every pair of ``tls`` (m) and ``step_times`` (s or "free"), one tray per row.

    ``cfg``, ``tray``, ``free``, ``bounds``, ``objective``, ``hip_torque``, ``pelvis``,
    ``n_intervals``, ``refinement``, ``locked_baseline`` as :class:`Designer`; ``progress(n)``
    is called as rows are done.
    """
    t0 = time.perf_counter()
    des = Designer(cfg, tray, free=free, bounds=bounds, objective=objective, hip_torque=hip_torque,
                   pelvis=pelvis, n_intervals=n_intervals, refinement=refinement, locked_baseline=locked_baseline)
    rows = []
    for st in step_times:
        for TL in tls:
            rows.append(des.row(TL, st))
            if progress:
                progress(1)
    return DesignRun(rows, des, time.perf_counter() - t0)


__all__ = ["Designer", "DesignRow", "DesignRun", "LockedBallProblem", "locked_ball_problem", "run_design"]


def row_label(row: DesignRow) -> str:
    """``TL_0.300_T_0.900`` (or ``T_free``): the row's group and file suffix."""
    st = "free" if isinstance(row.step_time, str) else f"{row.step_time:.3f}"
    return f"TL_{row.TL:.3f}_T_{st}"


#: Units of the design table's columns.
TABLE_UNITS = {
    "TL": "m", "step_time": "s", "valid": "1", "t_f": "s", "R": "m", "mount": "m", "alpha_min_deg": "deg",
    "alpha_max_deg": "deg", "hip_effort": "N^2 m^2 s", "template_hip_effort": "N^2 m^2 s",
    "locked_hip_effort": "N^2 m^2 s", "ratio_to_locked": "1", "theta_min_deg": "deg", "theta_max_deg": "deg",
    "tilt_work": "J", "peak_tilt_torque": "N m", "rms_tilt_torque": "N m", "peak_tilt_rate": "rad/s",
    "mean_electrical_power": "W", "resolve_t_f": "s", "resolve_agrees": "1", "hip_torque_needed": "N m",
}


def design_datasets(run: DesignRun) -> dict:
    """The ``design`` artifact: ``table/`` columns and per row ``rows/<label>/`` (the designed gait, the
    template's and the locked ball's hip torque, the bench run)."""
    from coretray_cli.io.artifacts import Dataset
    out = {}
    table = run.table()
    for key, unit in TABLE_UNITS.items():
        out[f"table/{key}"] = Dataset(np.array([r[key] for r in table], float), unit)
    out["table/row"] = Dataset(np.array([row_label(r) for r in run.rows], dtype=object), "text")
    for r in run.rows:
        g = f"rows/{row_label(r)}"
        if r.gait is not None:
            s, o = r.gait, r.outputs
            prob = r.design_problem
            out.update({
                f"{g}/time": Dataset(s.time, "s", "collocation points of the designed gait's step"),
                f"{g}/x": Dataset(s.x, ", ".join(prob.state_units), f"state [{', '.join(prob.state_names)}]"),
                f"{g}/u": Dataset(s.u, "N m", "inputs [hip torque(s), tilt torque at the tray]"),
                f"{g}/grf": Dataset(s.grf, "N", "stance-foot force [F_T, F_N]"),
                f"{g}/theta": Dataset(o["theta"], "rad", "the ball along the tray's path"),
                f"{g}/phi": Dataset(o["phi"], "rad", "tilt of the tray"),
                f"{g}/tilt_torque": Dataset(o["tilt_torque"], "N m", "tilt torque tau: the motor's current torque "
                                            "reflected through the gearbox (of which N^2 J_r phiddot spins the rotor)"),
                f"{g}/motor_speed": Dataset(o["motor_speed"], "rad/s", "tilt motor's shaft speed"),
                f"{g}/electrical_power": Dataset(o["electrical_power"], "W", "tilt motor's electrical power"),
                f"{g}/ball_position": Dataset(o["ball_position"], "m", "ball centre [x, y lateral, z up]"),
                f"{g}/mesh": Dataset(s.nodes, "1", "mesh node phases"),
            })
        if r.template is not None and r.template.feasible:
            out[f"{g}/template/time"] = Dataset(r.template.time, "s", "the template tray's coupled gait")
            out[f"{g}/template/x"] = Dataset(r.template.x, "rad, rad/s", "its state")
            out[f"{g}/template/u"] = Dataset(r.template.u, "N m", "its inputs [hip torque(s), tilt torque]")
        if r.locked is not None and r.locked.feasible:
            out[f"{g}/locked/time"] = Dataset(r.locked.time, "s", "the walker with the ball locked at the hip")
            lp = run.designer.locked_problem(r.step_time)
            out[f"{g}/locked/x"] = Dataset(r.locked.x, ", ".join(lp.state_units), f"its state [{', '.join(lp.state_names)}]")
            out[f"{g}/locked/u"] = Dataset(r.locked.u, ", ".join(lp.input_units),
                                           f"its inputs [{', '.join(lp.input_names)}]: hip torque(s), rail force")
        if r.profile:
            out[f"{g}/tilt_profile/time"] = Dataset(r.profile[0], "s", f"tilt profile over {PROFILE_STEPS} steps")
            out[f"{g}/tilt_profile/phi"] = Dataset(r.profile[1], "rad", "tilt profile (tilt.csv)")
        if r.bench is not None:
            b = r.bench.result
            out[f"{g}/bench/time"] = Dataset(b.time, "s", "simulate-tray of the designed tray and tilt profile on "
                                                          "a fixed bench")
            out[f"{g}/bench/theta"] = Dataset(b.theta, "rad", "the ball on the bench")
            out[f"{g}/bench/phi"] = Dataset(b.phi, "rad", "the tilt played on the bench (smoothed)")
    return out


def design_group_attrs(run: DesignRun) -> dict:
    """Per row of ``run``: the design, the checks, the notes (group attributes of design.h5)."""
    attrs = {}
    for r, t in zip(run.rows, run.table()):
        a = dict(t)
        a["notes"] = list(r.notes)
        if r.gait is not None:
            d = r.outputs["design"]
            a.update(alpha_coefficients=np.asarray(d.alpha, float), strike_valid=r.gait.strikes_valid,
                     swing_valid=r.gait.swing_valid, local_defect=r.gait.local_defect,
                     n_intervals=r.gait.n_intervals, solver_status=r.gait.solver_status,
                     tilt_impulse=r.outputs["tilt_impulse"],
                     **{f"motor_{k}": v for k, v in r.outputs["motor"].items()})
        if r.elastic is not None:
            a.update(hip_torque_needed=r.elastic.value, elastic_verified=r.elastic.verified,
                     active_constraints=list(r.elastic.active))
        diff = r.resolve_differences()
        if diff is not None:
            a.update({f"resolve_{k}_difference": v for k, v in diff.items() if k != "hip_effort_allowed"})
        if r.bench is not None:
            b = r.bench.result
            a.update(bench_theta_min=float(b.theta.min()), bench_theta_max=float(b.theta.max()),
                     bench_events=len(b.events))
        attrs[f"rows/{row_label(r)}"] = a
    return attrs


def _on_mesh(sol: GaitSolution | None, n_intervals: int) -> GaitSolution | None:
    """The answer on the starting mesh of ``n_intervals`` (before refinement), if there is one."""
    if sol is None or not sol.feasible:
        return None
    for cand in (sol, sol.start):
        if cand is not None and cand.n_intervals == n_intervals and cand.feasible:
            return cand
    return None


def run_shared_design(cfg: BipedConfig, tray: TrayConfig, tls: Sequence[float], step_times: Sequence, *,
                      free: Sequence[str] = ("R", "alpha", "mount"), bounds: DesignBounds = DesignBounds(),
                      objective: str = "effort", hip_torque: str = "bounded", pelvis: str | None = None,
                      n_intervals: int = 32, refinement: MeshRefinement | None = MeshRefinement(),
                      locked_baseline: bool = True, progress: Callable[[int], None] | None = None) -> DesignRun:
    """One tray for every row of ``tls`` (m) and ``step_times`` (s or "free"), with a gait (and tilt
    profile) per row; ``cfg``, ``tray``, ``free``, ``bounds``, ``objective``, ``hip_torque``,
    ``pelvis``, ``n_intervals``, ``refinement``, ``locked_baseline`` and ``progress`` as
    :func:`run_design`.

    The rows' design problems are solved as one NLP whose tray parameters are tied equal
    (the sum of the rows' objectives; each row's hip effort held at its template's), started
    from the template tray's gaits on the starting mesh. Each row is then finished as a row
    of :func:`run_design`: the re-solve with the shared tray fixed (refined and checked), its
    tilt profile, its bench run and the locked-ball baseline (as :meth:`Designer.locked`: the best
    of a cold start and warm starts from the template's and the row's gaits). The rows' own gaits
    stay on the starting mesh (the joint NLP is not refined); their refined counterparts are the
    re-solves.
    """
    t0 = time.perf_counter()
    des = Designer(cfg, tray, free=free, bounds=bounds, objective=objective, hip_torque=hip_torque,
                   pelvis=pelvis, n_intervals=n_intervals, refinement=refinement, locked_baseline=locked_baseline)
    spec = [(TL, st) for st in step_times for TL in tls]
    templates, trs, x0s, probs = _shared_rows(des, spec, n_intervals, capped=hip_torque == "bounded")
    parts, stats, elapsed = _solve_tied(spec, trs, x0s, probs)
    rows = []
    for r, ((TL, st_r), tr, prob) in enumerate(zip(spec, trs, probs)):
        gait = unpack_solution(tr, TL, parts[r], str(stats["return_status"]), int(stats["iter_count"]), elapsed)
        tm = templates[r][0]
        row = DesignRow(TL, st_r, tm, gait if gait.feasible else None, None,
                        template_outputs=gait_outputs(templates[r][1], tm) if tm.feasible else {})
        row.design_problem = prob
        if not gait.feasible:
            row.notes.append(f"the shared design did not converge ({gait.solver_status})")
        else:
            des._finish(row, prob, TL, st_r)
        if locked_baseline:
            des.locked(row, st_r)
        row.solve_time_s = elapsed / len(spec)
        rows.append(row)
        if progress:
            progress(1)
    return DesignRun(rows, des, time.perf_counter() - t0, shared_geometry=True)


def _shared_rows(des: "Designer", spec: list, n_intervals: int, *, capped: bool):
    """Per row ``(TL, step time)`` of ``spec``: the template tray's gait and problem, the row's design
    transcription on ``n_intervals`` (its hip effort held at the template's when ``capped``), its
    start (the template's gait mapped onto it) and its problem."""
    templates, trs, x0s, probs = [], [], [], []
    for TL, st in spec:
        ts = des.solver(("template", st), lambda: des.problem(st))
        tm = ts.solve(TL)
        templates.append((tm, ts.problem))
        ds = des.solver(("capped" if capped else "design", st), lambda: des.problem(
            st, free=des.free, bounds=des.bounds, hip_effort_cap=1.0 if capped else None))
        prob = ds.problem
        tr = ds.cache.transcription(n_intervals)
        if capped:
            cap = gait_outputs(ts.problem, tm)["hip_effort"] * (1 + CAP_SLACK) + 1e-9 if tm.feasible else 1e6
            tr = prob.with_limits(tr, hip_effort_cap=cap)
        start = _on_mesh(tm, n_intervals)
        x0s.append(map_coupled(start, ts.problem, tr) if start is not None else tr.initial_guess(TL=TL))
        trs.append(tr)
        probs.append(prob)
    return templates, trs, x0s, probs


def _solve_tied(spec: list, trs: list, x0s: list, probs: list):
    """The rows' NLPs ``trs`` (at the TLs of ``spec``, started from ``x0s``) as one, their tray
    parameters (R, mount, the alpha series of ``probs``' extras) tied equal and their objectives
    summed: each row's part of the answer (``x, g, f, lam_x, lam_g``), Ipopt's stats and the solve
    time (s)."""
    from coretray_cli.gait.collocation import IPOPT_OPTIONS

    tied = [ex.name for ex in probs[0].extras if ex.name in ("R", "mount") or ex.name.startswith("alpha_")]
    W, f, g, fns = [], 0, [], []
    for r, ((TL, _), tr) in enumerate(zip(spec, trs)):
        fn = ca.Function(f"nlp{r}", [tr.nlp["x"], tr.nlp["p"]], [tr.nlp["f"], tr.nlp["g"]])
        w = ca.SX.sym(f"w{r}", tr.nlp["x"].shape[0])
        fr, gr = fn(w, tr.params(TL))
        W.append(w)
        f += fr
        g.append(gr)
        fns.append(fn)
    ties = []
    for r in range(1, len(trs)):
        for name in tied:
            i0 = trs[0].n_body + 1 + probs[0].extra_index(name)
            ir = trs[r].n_body + 1 + probs[r].extra_index(name)
            ties.append(W[r][ir] - W[0][i0])
    nlp = {"x": ca.vertcat(*W), "f": f, "g": ca.vertcat(*(g + ties))}
    solver = ca.nlpsol("shared_design", "ipopt", nlp, dict(IPOPT_OPTIONS))
    lbx = np.concatenate([tr.lbx for tr in trs])
    ubx = np.concatenate([tr.ubx for tr in trs])
    lbg = np.concatenate([tr.lbg for tr in trs] + [np.zeros(len(ties))])
    ubg = np.concatenate([tr.ubg for tr in trs] + [np.zeros(len(ties))])
    t1 = time.perf_counter()
    res = solver(x0=np.concatenate(x0s), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    elapsed = time.perf_counter() - t1
    w_all, g_all = np.asarray(res["x"]).ravel(), np.asarray(res["g"]).ravel()
    lx, lg = np.asarray(res["lam_x"]).ravel(), np.asarray(res["lam_g"]).ravel()
    parts, ox, og = [], 0, 0
    for r, ((TL, _), tr) in enumerate(zip(spec, trs)):
        nxr, ngr = tr.nlp["x"].shape[0], tr.nlp["g"].shape[0]
        wr = w_all[ox: ox + nxr]
        parts.append({"x": wr, "g": g_all[og: og + ngr], "f": float(fns[r](wr, tr.params(TL))[0]),
                      "lam_x": lx[ox: ox + nxr], "lam_g": lg[og: og + ngr]})
        ox, og = ox + nxr, og + ngr
    return parts, solver.stats(), elapsed
