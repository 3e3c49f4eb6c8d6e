"""What ``solve-gait`` writes: the problem, the gaits and elastic answers, and how they were found.

:class:`GaitRun` is the stage's result: ``datasets()`` and ``attrs()`` (and
``group_attrs()`` for the per-TL groups) are what :func:`~coretray_cli.io.artifacts.write_artifact`
stores. Per TL a group ``gaits/TL_<TL>/`` holds the gait over one cycle of steps
(or, where there is none, the last answer tried) and, for a step length without a
gait, ``gaits/TL_<TL>/elastic/`` the checked gait at 1.01 times ``ps_deviation_needed``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from coretray_cli.gait.collocation import HermiteSimpson
from coretray_cli.gait.elastic import VERIFY_FACTOR, ElasticAnswer, checked
from coretray_cli.gait.problem import GaitProblem
from coretray_cli.gait.refine import MeshRefinement
from coretray_cli.gait.solver import COARSE_MESHES, COLD_PHASES, GaitSolution
from coretray_cli.gait.defaults import IMPROVE_MARGIN, IMPROVE_TRIGGER
from coretray_cli.gait.sweep import SweepResult

#: Units of the summary table's columns.
SUMMARY_UNITS = {
    "TL": "m", "feasible": "1", "strikes_valid": "1", "swing_valid": "1", "valid": "1", "t_f": "s",
    "time_scale": "1", "s_0": "1", "mount_offset": "m", "peak_u1": "N m", "peak_u2": "N", "min_FN": "N",
    "iterations": "1", "solve_time_s": "s", "n_intervals": "1", "local_defect": "rad, rad/s (m, m/s)",
    "ps_deviation_needed": "m", "elastic_verified": "1", "support_moment_peak": "N m",
    "support_moment_impulse": "N m s", "active_constraints": "text",
}


def group_name(TL: float) -> str:
    """``TL_0.300`` (mm resolution; finer TL keep more digits)."""
    txt = f"{TL:.3f}"
    if abs(float(txt) - TL) > 1e-12:
        txt = f"{TL:.6g}"
    return f"TL_{txt}"


@dataclass
class GaitRun:
    """Everything ``solve-gait`` writes: the problem, the sweep's answers and how they were found."""

    problem: GaitProblem
    sweep: SweepResult
    warm: bool
    n_intervals: int
    build_time_s: float
    ps_path: str = ""
    refinement: MeshRefinement | None = None
    sizes_built: list = field(default_factory=list)
    transcription: str = HermiteSimpson().description
    second_pass: bool = False
    #: The ``summary/`` datasets and their units.
    summary_units: ClassVar[dict] = SUMMARY_UNITS

    @property
    def solutions(self) -> list[GaitSolution]:
        return self.sweep.solutions

    @property
    def elastic(self) -> dict[float, ElasticAnswer]:
        return self.sweep.elastic

    def valid(self, sol: GaitSolution) -> bool:
        """True if ``sol`` is a gait that passes every check (strikes, single swing, local defect within
        tolerance)."""
        return checked(sol, self.refinement)

    def answered(self, sol: GaitSolution) -> bool:
        """True if the TL of ``sol`` has a checked gait or a found elastic answer."""
        ans = self.elastic.get(sol.TL)
        return self.valid(sol) or (ans is not None and ans.found)

    def summary_row(self, sol: GaitSolution) -> dict:
        """The summary table's line of ``sol``."""
        ans = self.elastic.get(sol.TL)
        feas = sol.feasible
        return {
            "TL": sol.TL, "feasible": feas, "strikes_valid": sol.strikes_valid, "swing_valid": sol.swing_valid,
            "valid": self.valid(sol), "t_f": sol.t_f, "time_scale": sol.time_scale, "s_0": sol.s_0,
            "mount_offset": sol.offset, "peak_u1": float(np.abs(sol.u[:, :-1]).max()),
            "peak_u2": float(np.abs(sol.u[:, -1]).max()), "min_FN": float(sol.grf[:, 1].min()),
            "iterations": sol.iterations, "solve_time_s": sol.solve_time_s, "n_intervals": sol.n_intervals,
            "local_defect": sol.local_defect,
            "ps_deviation_needed": ans.ps_deviation_needed if ans is not None else float("nan"),
            "elastic_verified": bool(ans is not None and ans.verified),
            "support_moment_peak": sol.support_peak(), "support_moment_impulse": sol.support_impulse(),
            "active_constraints": "; ".join(ans.active) if ans is not None else "",
        }

    # ------------------------------------------------------------------ datasets
    def _trajectory(self, prefix: str, s: GaitSolution) -> dict:
        from coretray_cli.io.artifacts import Dataset
        p = self.problem
        out = {
            f"{prefix}/time": Dataset(s.time, "s", "collocation points (nodes and interval midpoints), step "
                                                   "after step of the cycle"),
            f"{prefix}/step": Dataset(s.step, "1", "step of the cycle each sample belongs to"),
            f"{prefix}/x": Dataset(s.x, ", ".join(p.state_units), f"state [{', '.join(p.state_names)}]"),
            f"{prefix}/u": Dataset(s.u, ", ".join(p.input_units), f"inputs [{', '.join(p.input_names)}]"),
            f"{prefix}/grf": Dataset(s.grf, "N", "stance-foot force [F_T along, F_N normal to the ground]"),
            f"{prefix}/d_des": Dataset(s.d_des, "m", "the tray's path for d_t: mount offset + PS(sigma)"),
            f"{prefix}/mesh": Dataset(s.nodes, "1", "mesh node phases s_k = t_k / t_f (N + 1)"),
        }
        if p.pelvis_model == "level":
            out[f"{prefix}/support_moment"] = Dataset(
                s.support_moment, "N m", "external couple holding the level rail, M_t d_t (g + y_hip''), "
                                         "counter-clockwise positive (docs/model.md, pelvis models)")
        return out

    def datasets(self) -> dict:
        """Per TL a group ``gaits/TL_<TL>/`` (and its ``elastic/``) and the ``summary/`` datasets."""
        from coretray_cli.io.artifacts import Dataset
        out = {}
        for s in self.solutions:
            g = f"gaits/{group_name(s.TL)}"
            out.update(self._trajectory(g, s))
            ans = self.elastic.get(s.TL)
            if ans is not None and ans.gait is not None and ans.gait.feasible:
                out.update(self._trajectory(f"{g}/elastic", ans.gait))
        rows = [self.summary_row(s) for s in self.solutions]
        for key, unit in self.summary_units.items():
            vals = [r[key] for r in rows]
            out[f"summary/{key}"] = Dataset(np.array(vals, dtype=object if unit == "text" else None), unit)
        return out

    def group_attrs(self) -> dict:
        attrs = {}
        for s in self.solutions:
            a = {"TL": s.TL, "feasible": s.feasible, "valid": self.valid(s), "solver_status": s.solver_status,
                 "iterations": s.iterations, "solve_time_s": s.solve_time_s, "t_f": s.t_f,
                 "time_scale": s.time_scale, "s_0": s.s_0, "mount_offset": s.offset,
                 "objective": s.objective, "max_constraint_violation": s.max_constraint_violation,
                 "local_defect": s.local_defect, "n_intervals": s.n_intervals,
                 "refinement_rounds": s.refinement_rounds,
                 "defect_history": np.asarray(s.defect_history, float),
                 "warm_start_from": "none" if s.warm_from is None else f"{s.warm_from:.6g}",
                 "continuation_via": np.asarray(s.via, float)}
            for k, (st, sw) in enumerate(zip(s.strikes, s.swings)):
                suffix = "" if k == 0 else f"_step{k}"
                a.update({f"{key}{suffix}": v for key, v in st.as_attrs().items()})
                a.update({f"{key}{suffix}": v for key, v in sw.as_attrs().items()})
            if self.problem.pelvis_model == "level":
                a.update(support_moment_peak=s.support_peak(), support_moment_impulse=s.support_impulse(),
                         externally_supported=True)
            g = f"gaits/{group_name(s.TL)}"
            attrs[g] = a
            ans = self.elastic.get(s.TL)
            if ans is not None:
                a.update(ps_deviation_needed=ans.ps_deviation_needed, elastic_verified=ans.verified,
                         active_constraints=list(ans.active), elastic_notes=list(ans.notes),
                         elastic_solve_time_s=ans.solve_time_s)
                if ans.gait is not None and ans.gait.feasible:
                    gt = ans.gait
                    ea = {"ps_deviation_needed": ans.ps_deviation_needed, "ps_tolerance": gt.eps,
                          "tolerance_factor": VERIFY_FACTOR, "verified": ans.verified, "feasible": gt.feasible,
                          "valid": self.valid(gt), "t_f": gt.t_f, "time_scale": gt.time_scale, "s_0": gt.s_0,
                          "mount_offset": gt.offset, "local_defect": gt.local_defect,
                          "n_intervals": gt.n_intervals, "solver_status": gt.solver_status,
                          "active_constraints": list(ans.active)}
                    for k, (st, sw) in enumerate(zip(gt.strikes, gt.swings)):
                        suffix = "" if k == 0 else f"_step{k}"
                        ea.update({f"{key}{suffix}": v for key, v in st.as_attrs().items()})
                        ea.update({f"{key}{suffix}": v for key, v in sw.as_attrs().items()})
                    attrs[f"{g}/elastic"] = ea
        return attrs

    def counts(self) -> dict:
        """How many TLs have a checked gait, an elastic answer (verified or not), or no answer."""
        n_valid = sum(self.valid(s) for s in self.solutions)
        el = [a for a in self.elastic.values() if a.found]
        return {"n_tl": len(self.solutions), "n_feasible": sum(s.feasible for s in self.solutions),
                "n_strikes_valid": sum(s.strikes_valid for s in self.solutions),
                "n_swing_valid": sum(s.swing_valid for s in self.solutions),
                "n_valid": n_valid, "n_elastic": len(el), "n_elastic_verified": sum(a.verified for a in el),
                "n_no_answer": sum(not self.answered(s) for s in self.solutions)}

    def attrs(self) -> dict:
        """File attributes: the problem, the transcription, the sweep strategy and the counts."""
        p = self.problem
        x0, xf, tf = p.initial_guess()
        st = p.timing.step_time
        out = {
            "objective": p.objective_name, "pelvis": p.pelvis_model,
            "externally_supported": p.pelvis_model == "level",
            "support": ("the level rail is held by an external couple (support_moment); these gaits are "
                        "externally supported") if p.pelvis_model == "level" else "none: gravity and the ground only",
            "ps_tolerance": p.ps_tolerance, "impact": p.impact_variant,
            "step_time": st if isinstance(st, str) else float(st),
            "step_time_s": p.fixed_step_time if p.fixed_step_time is not None else float("nan"),
            "phase": "none" if p.ps is None else (p.timing.phase if p.timing.phase_free else float(p.timing.phase)),
            "steps_per_cycle": p.K, "mount": p.mount,
            "strike_constraints": "physically valid" if p.valid_strikes else "paper eq. (5) as printed",
            "swing_constraint": ("one forward swing per step (a wind-up before and a retraction after it "
                                 "allowed)") if p.single_swing else "none (eq. 5 as printed)",
            "transcription": self.transcription, "n_intervals": self.n_intervals,
            "mesh_refinement": self._refinement_attrs(),
            "initial_guess": {"x0": list(x0), "xf": list(xf), "t_f": tf,
                              "interpolation": "straight line in the state, zero inputs",
                              "cold_start": ("the TL nearest sweep_start, by mesh continuation "
                                             f"{list(COARSE_MESHES)} then n_intervals, from the mirrored "
                                             "postures of that TL and then from x0, xf above"
                                             + (f", each at the ball's phases {list(COLD_PHASES)}"
                                                if p.extra_index("s_0") is not None else "")
                                             + "; the best answer that passes the strike and swing "
                                               "checks is kept")},
            "warm_start": self.warm, "sweep_order": [float(t) for t in self.sweep.order],
            "second_pass": {"enabled": self.second_pass, "replaced": [float(t) for t in self.sweep.improved],
                            "time_s": self.sweep.improve_time_s, "trigger": IMPROVE_TRIGGER,
                            "margin": IMPROVE_MARGIN},
            "elastic": {"tls": [float(t) for t in sorted(self.elastic)], "time_s": self.sweep.elastic_time_s,
                        "verify_factor": VERIFY_FACTOR,
                        "meaning": "smallest max |d_t - d_t_des| (m) for which a checked gait exists (local: "
                                   "an upper bound)"},
            "ps": self.ps_path if p.ps is not None else "none",
            "ps_coefficients": [float(c) for c in p.ps.coefficients] if p.ps is not None else [],
            "ps_cycle_duration": p.cycle_duration, "mount_offset": p.cfg.mount_offset,
            "build_time_s": self.build_time_s,
        }
        out.update(self.counts())
        return out

    def _refinement_attrs(self) -> dict:
        r = self.refinement
        if r is None or not r.enabled:
            return {"enabled": False}
        return {"enabled": True, "defect_tol": r.tol, "defect_units": "rad, rad/s (m, m/s)",
                "max_intervals": r.max_intervals, "max_rounds": r.max_rounds, "interval_multiple": r.multiple,
                "safety": r.safety, "rule": "split intervals by predicted defect e_k / n_k^5 (greedy)",
                "sizes_built": [int(n) for n in self.sizes_built]}
