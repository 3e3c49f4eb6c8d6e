"""What ``solve-gait --tray`` writes: the coupled gaits, their tilt motor against its limits, the ball's path.

:class:`CoupledRun` is the stage's result, laid out as solve-gait's
(:class:`~coretray_cli.gait.result.GaitRun`: a group ``gaits/TL_<TL>/`` per step length,
``summary/`` columns), with what the tray adds: ``theta`` and ``phi`` (rad), the tilt
torque at the tray and at the motor (N m), the tilt's mechanical and the motor's
electrical power (W), the ball's path in the world (m), and per gait the motor's peak
and RMS torque, peak speed and mean electrical power against its limits. A step length
without a gait has its elastic answer (:mod:`coretray_cli.coupled.elastic`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from coretray_cli.gait.elastic import VERIFY_FACTOR
from coretray_cli.gait.result import GaitRun, group_name
from coretray_cli.gait.solver import GaitSolution


def simpson(t: np.ndarray, v: np.ndarray, step: np.ndarray | None = None) -> float:
    """``int v dt`` over collocation samples at times ``t`` (nodes and midpoints, the steps told apart by
    ``step``) by Simpson's rule."""
    t, v = np.asarray(t, float), np.asarray(v, float)
    steps = [np.arange(t.size)] if step is None else [np.flatnonzero(step == k) for k in np.unique(step)]
    total = 0.0
    for i in steps:
        tt, vv = t[i], v[i]
        total += float(np.sum((tt[2::2] - tt[0:-1:2]) / 6 * (vv[0:-1:2] + 4 * vv[1::2] + vv[2::2])))
    return total


def gait_outputs(problem, sol: GaitSolution) -> dict:
    """The tray's side of the coupled gait ``sol`` of ``problem``: arrays at the samples and scalars (SI)."""
    mdl, nq = problem.model, problem.nq
    x, u = sol.x, sol.u
    e = sol.w[-len(problem.extras):] if problem.extras else np.zeros(0)
    p = problem.tray_vector(e)
    tau = u[:, -1]
    phid = x[:, nq + mdl.phi_index]
    motor = problem.motor
    ball = np.asarray(mdl.ball_position.map(x.shape[0])(x[:, :nq].T, p)).T
    P_el = np.asarray(motor.electrical_power(tau, phid), float)
    hip = u[:, :-1]
    rep = motor.report(sol.time, tau, phid, integrate=lambda t, v: simpson(t, v, sol.step))
    # the strike: the gearbox's impulsive torque on the tilt axis
    last = np.flatnonzero(sol.step == 0)[-1]
    _, _, _, _, tilt_impulse = (np.asarray(v).ravel() for v in mdl.impact(problem.impact)(x[last], p))
    return dict(
        theta=x[:, mdl.theta_index], phi=x[:, mdl.phi_index], theta_dot=x[:, nq + mdl.theta_index], phi_dot=phid,
        tilt_torque=tau, motor_torque=tau / motor.gear_ratio, motor_speed=phid * motor.gear_ratio,
        tilt_power=tau * phid, electrical_power=P_el, ball_position=ball, design=problem.design_from(e),
        hip_effort=simpson(sol.time, np.sum(hip ** 2, axis=1), sol.step),
        tilt_effort=simpson(sol.time, tau ** 2, sol.step),
        tilt_work=simpson(sol.time, tau * phid, sol.step),
        electrical_energy_drawn=simpson(sol.time, np.maximum(P_el, 0.0), sol.step),
        electrical_energy_signed=simpson(sol.time, P_el, sol.step),
        tilt_impulse=float(tilt_impulse[0]) if tilt_impulse.size else 0.0,
        motor=rep,
    )


#: Units of the coupled summary's columns.
SUMMARY_UNITS = {
    "TL": "m", "feasible": "1", "strikes_valid": "1", "swing_valid": "1", "motor_within_limits": "1", "valid": "1",
    "t_f": "s", "peak_hip_torque": "N m", "hip_effort": "N^2 m^2 s", "peak_tilt_torque": "N m",
    "rms_tilt_torque": "N m", "peak_tilt_rate": "rad/s", "mean_electrical_power": "W", "tilt_work": "J",
    "theta_min": "rad", "theta_max": "rad", "phi_min": "rad", "phi_max": "rad", "min_FN": "N",
    "local_defect": "rad, rad/s", "n_intervals": "1", "iterations": "1", "solve_time_s": "s",
    "support_moment_peak": "N m", "elastic_quantity": "text", "elastic_value": "1 or N m",
    "elastic_verified": "1", "active_constraints": "text",
}


@dataclass
class CoupledRun(GaitRun):
    """Everything ``solve-gait --tray`` writes (the problem is a
    :class:`~coretray_cli.coupled.problem.CoupledGaitProblem`)."""

    tray_path: str = ""
    summary_units: ClassVar[dict] = SUMMARY_UNITS
    _outputs: dict = field(default_factory=dict, repr=False)

    def outputs(self, sol: GaitSolution) -> dict:
        """:func:`gait_outputs` of the solution ``sol`` (computed once)."""
        key = id(sol)
        if key not in self._outputs:
            self._outputs[key] = (sol, gait_outputs(self.problem, sol))
        return self._outputs[key][1]

    def valid(self, sol: GaitSolution) -> bool:
        """True if ``sol`` passes every check of solve-gait, with the tilt motor within its limits."""
        if not super().valid(sol):
            return False
        return bool(self.outputs(sol)["motor"]["within_limits"])

    def summary_row(self, sol: GaitSolution) -> dict:
        o = self.outputs(sol)
        m = o["motor"]
        ans = self.elastic.get(sol.TL)
        return {
            "TL": sol.TL, "feasible": sol.feasible, "strikes_valid": sol.strikes_valid,
            "swing_valid": sol.swing_valid, "motor_within_limits": bool(m["within_limits"]), "valid": self.valid(sol),
            "t_f": sol.t_f, "peak_hip_torque": float(np.abs(sol.u[:, :-1]).max(initial=0.0)),
            "hip_effort": o["hip_effort"], "peak_tilt_torque": m["peak_torque"], "rms_tilt_torque": m["rms_torque"],
            "peak_tilt_rate": m["peak_tilt_rate"], "mean_electrical_power": m["mean_power_drawn"],
            "tilt_work": o["tilt_work"], "theta_min": float(o["theta"].min()), "theta_max": float(o["theta"].max()),
            "phi_min": float(o["phi"].min()), "phi_max": float(o["phi"].max()), "min_FN": float(sol.grf[:, 1].min()),
            "local_defect": sol.local_defect, "n_intervals": sol.n_intervals, "iterations": sol.iterations,
            "solve_time_s": sol.solve_time_s, "support_moment_peak": sol.support_peak(),
            "elastic_quantity": ans.quantity if ans is not None else "",
            "elastic_value": ans.value if ans is not None else float("nan"),
            "elastic_verified": bool(ans is not None and ans.verified),
            "active_constraints": "; ".join(ans.active) if ans is not None else "",
        }

    def _trajectory(self, prefix: str, s: GaitSolution) -> dict:
        from coretray_cli.io.artifacts import Dataset
        p = self.problem
        out = super()._trajectory(prefix, s)
        out[f"{prefix}/d_des"] = Dataset(s.d_des, "m", "the ball's displacement along the pelvis from the hip, "
                                                      "mount + R sin(theta)")
        out[f"{prefix}/u"] = Dataset(s.u, "N m", f"inputs [{', '.join(p.hip_names + ['tau'])}]: hip torque(s) and "
                                                 "the tilt torque at the tray")
        if p.pelvis_model == "level":
            out[f"{prefix}/support_moment"] = Dataset(
                s.support_moment, "N m", "external couple holding the level tray's pitch, from the ball's "
                                         "Newton-Euler equations, counter-clockwise positive (docs/model.md)")
        o = self.outputs(s)
        out.update({
            f"{prefix}/theta": Dataset(o["theta"], "rad", "the ball's angle along the tray's path"),
            f"{prefix}/phi": Dataset(o["phi"], "rad", "tilt of the tray about its axis (right hand, forward)"),
            f"{prefix}/tilt_torque": Dataset(o["tilt_torque"], "N m", "tilt torque tau: the motor's current torque "
                                             "reflected through the gearbox, N k_t i (of which N^2 J_r phiddot "
                                             "spins the rotor)"),
            f"{prefix}/motor_torque": Dataset(o["motor_torque"], "N m", "tilt motor's electromagnetic torque "
                                              "k_t i = tau / N (before the rotor's own inertia)"),
            f"{prefix}/motor_speed": Dataset(o["motor_speed"], "rad/s", "tilt motor's shaft speed"),
            f"{prefix}/tilt_power": Dataset(o["tilt_power"], "W", "mechanical power tau phidot out of the motor's "
                                            "current torque: into the tray and the rotor (N^2 J_r phiddot phidot)"),
            f"{prefix}/electrical_power": Dataset(o["electrical_power"], "W", "tilt motor's electrical power "
                                                  "tau phidot + R (tau / (N k_t))^2; negative: regenerating"),
            f"{prefix}/ball_position": Dataset(o["ball_position"], "m", "ball centre in the world [x forward, y "
                                               "lateral, z up], stance foot at the origin"),
        })
        return out

    def group_attrs(self) -> dict:
        attrs = super().group_attrs()
        for s in self.solutions:
            g = f"gaits/{group_name(s.TL)}"
            a = attrs[g]
            for key in ("ps_deviation_needed", "elastic_verified", "time_scale", "s_0"):
                a.pop(key, None)
            o = self.outputs(s)
            a.update({f"motor_{k}": v for k, v in o["motor"].items()})
            a.update(valid=self.valid(s), hip_effort=o["hip_effort"], tilt_effort=o["tilt_effort"],
                     tilt_work=o["tilt_work"], electrical_energy_drawn=o["electrical_energy_drawn"],
                     electrical_energy_signed=o["electrical_energy_signed"], tilt_impulse=o["tilt_impulse"],
                     tray_R=o["design"].R, tray_mount=o["design"].mount,
                     tray_alpha_coefficients=np.asarray(o["design"].alpha, float))
            ans = self.elastic.get(s.TL)
            if ans is not None:
                a.update({ans.quantity: ans.value, "elastic_verified": ans.verified})
                el = attrs.get(f"{g}/elastic")
                if el is not None:
                    # the gait's own checks at the checked limit; "valid" there would judge it against
                    # the nominal motor (which, for the motor's answer, it exceeds by construction)
                    el.pop("valid", None)
                    el["within_nominal_motor_limits"] = bool(self.outputs(ans.gait)["motor"]["within_limits"])
                    el.pop("ps_deviation_needed", None)
                    el.pop("ps_tolerance", None)
                    el.pop("s_0", None)
                    el.update({ans.quantity: ans.value, "limit_checked": ans.gait.eps})
        return attrs

    def attrs(self) -> dict:
        p = self.problem
        m = p.motor
        x0, xf, tf = p.initial_guess()
        out = {
            "coupled": True, "objective": p.objective_name, "pelvis": p.pelvis_model,
            "externally_supported": p.pelvis_model == "level",
            "support": ("the level tray is held by an external couple (support_moment); these gaits are externally "
                        "supported") if p.pelvis_model == "level" else "none: gravity and the ground only",
            "tray": self.tray_path, "tray_name": p.tray.name, "impact": p.impact,
            "hip_torque": p.hip_torque, "step_time": p.step_time if isinstance(p.step_time, str) else float(p.step_time),
            "pelvis_mass": p.cfg.pelvis_mass, "ball_mass": p.tray.ball.mass, "mount_offset": p.design.mount,
            "tray_R": p.design.R, "tray_alpha_coefficients": list(p.design.alpha),
            "tilt_limits_deg": list(np.degrees(p.tilt_limits())),
            "motor": m.name, "motor_peak_tray_torque": m.peak_tray_torque, "motor_rated_tray_torque": m.rated_tray_torque,
            "motor_max_tilt_rate": m.max_tilt_rate, "motor_supply_voltage": m.supply_voltage,
            "motor_reflected_inertia": m.reflected_inertia,
            "electrical_power_rule": "P = tau phidot + R (tau / (N k_t))^2; mean_power_drawn counts max(P, 0) "
                                     "(no regeneration credited), mean_power_signed credits it in full",
            "strike_constraints": "physically valid" if p.valid_strikes else "paper eq. (5) as printed",
            "swing_constraint": "one forward swing per step" if p.single_swing else "none",
            "transcription": self.transcription, "n_intervals": self.n_intervals,
            "mesh_refinement": self._refinement_attrs(),
            "initial_guess": {"x0": list(x0), "xf": list(xf), "t_f": tf},
            "warm_start": self.warm, "sweep_order": [float(t) for t in self.sweep.order],
            "second_pass": {"enabled": self.second_pass, "replaced": [float(t) for t in self.sweep.improved]},
            "elastic": {"tls": [float(t) for t in sorted(self.elastic)], "time_s": self.sweep.elastic_time_s,
                        "verify_factor": VERIFY_FACTOR,
                        "quantity": next(iter(self.elastic.values())).quantity if self.elastic else ""},
            "build_time_s": self.build_time_s,
        }
        out.update(self.counts())
        return out
