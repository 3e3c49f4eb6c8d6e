"""The sweep's one door into :mod:`coretray_cli.gait`: a design's TL sweep from its PS,
or of its tray on the coupled walker.

Every call into the gait solver goes through :func:`solve_gaits` (the decoupled chain)
or :func:`solve_coupled_gaits` (the coupled chain, :mod:`coretray_cli.coupled`), so
that a change of the gait API is made here and nowhere else in the sweep. The options
arrive as the plain mapping of :class:`~coretray_cli.sweep.spec.GaitOptions` (validated
there) plus the design's ``pelvis`` and ``step_time``; they are those of ``coretray
solve-gait`` (and ``solve-gait --tray``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

from coretray_cli.errors import InputError

#: Columns of each (design, TL) row that come from the gait solve: units, description.
GAIT_COLUMNS = {
    "TL": ("m", "step length"),
    "feasible": ("1", "Ipopt found a gait"),
    "strikes_valid": ("1", "the heel strike is physically valid"),
    "swing_valid": ("1", "one forward swing per step"),
    "valid": ("1", "a gait that passes every check: strikes, one forward swing, local defect"),
    "t_f": ("s", "step time"),
    "objective": ("1", "the solve's objective value (units: see objective_name)"),
    "objective_name": ("text", "what the solve minimised: fastest (t_f, s), effort (N^2 m^2 s), ..."),
    "peak_u1": ("N m", "largest |u1|, hip torque"),
    "peak_u2": ("N", "largest |u2|, rail force"),
    "min_FN": ("N", "smallest normal ground force"),
    "local_defect": ("rad, rad/s (m, m/s)", "largest interval defect re-integrated by DOP853"),
    "n_intervals": ("1", "collocation intervals of the final mesh"),
    "iterations": ("1", "Ipopt iterations"),
    "solver_status": ("text", "Ipopt's return status"),
    "max_constraint_violation": ("1", "largest constraint violation (mixed units)"),
    "time_scale": ("1", "cycle_duration / (steps_per_cycle t_f): how much faster than it does the "
                        "tray would have to move the ball"),
    "s_0": ("1", "the ball's phase at the strike"),
    "mount_offset": ("m", "rail position of the tray's x = 0"),
    "ps_deviation_needed": ("m", "no gait: the smallest max |d_t - d_t_des| for which one exists "
                                 "(an upper bound; NaN when a gait exists or none was found)"),
    "elastic_verified": ("1", "a re-solve at 1.01 ps_deviation_needed passed the checks"),
    "active_constraints": ("text", "constraints and bounds active at the elastic answer"),
    "support_moment_peak": ("N m", "level pelvis: largest external couple holding the rail"),
    "support_moment_impulse": ("N m s", "level pelvis: integral of |support moment| over the step"),
    "solve_time_s": ("s", "Ipopt's time for this TL"),
}


#: Descriptions of the coupled run's summary columns (their units are
#: :data:`coretray_cli.coupled.result.SUMMARY_UNITS`).
_COUPLED_DESCRIPTIONS = {
    "TL": "step length",
    "feasible": "Ipopt found a coupled gait",
    "strikes_valid": "the heel strike is physically valid",
    "swing_valid": "one forward swing per step",
    "motor_within_limits": "the tilt motor stays within its peak and rated torque, speed and voltage",
    "valid": "a gait that passes every check: strikes, one forward swing, local defect, tilt motor",
    "answered": "a checked gait, or no gait but a found elastic answer",
    "t_f": "step time",
    "peak_hip_torque": "largest |hip torque|",
    "hip_effort": "int sum u_hip^2 dt over the step",
    "peak_tilt_torque": "largest |tau|, tilt motor's torque at the tray",
    "rms_tilt_torque": "RMS of tau over the step",
    "peak_tilt_rate": "largest |phidot|",
    "mean_electrical_power": "tilt motor's mean drawn electrical power (no regeneration credited)",
    "tilt_work": "int tau phidot dt over the step",
    "theta_min": "smallest ball angle along the tray",
    "theta_max": "largest ball angle along the tray",
    "phi_min": "smallest tilt of the tray",
    "phi_max": "largest tilt of the tray",
    "min_FN": "smallest normal ground force",
    "local_defect": "largest interval defect re-integrated by DOP853",
    "n_intervals": "collocation intervals of the final mesh",
    "iterations": "Ipopt iterations",
    "solve_time_s": "Ipopt's time for this TL",
    "support_moment_peak": "level pelvis: largest external couple holding the tray",
    "elastic_quantity": "no checked gait: what the elastic answer measures (tilt_motor_factor_needed: "
                        "factor on the motor's torques, 1; hip_torque_needed: hip bound, N m)",
    "elastic_value": "the elastic answer's value (units: see elastic_quantity; NaN when none)",
    "elastic_verified": "a re-solve at 1.01 times the elastic answer passed the checks",
    "active_constraints": "constraints and bounds active at the elastic answer",
    "objective": "the solve's objective value (units: see objective_name)",
    "objective_name": "what the solve minimised: fastest (t_f, s), effort (N^2 m^2 s), electrical (J), ...",
    "solver_status": "Ipopt's return status",
    "max_constraint_violation": "largest constraint violation (mixed units)",
}


def coupled_columns() -> dict[str, tuple[str, str]]:
    """Columns of each (design, TL) row of the coupled chain: name -> (units, description);
    the coupled run's summary (:data:`~coretray_cli.coupled.result.SUMMARY_UNITS`) and
    what the solve adds."""
    from coretray_cli.coupled.result import SUMMARY_UNITS

    units = dict(SUMMARY_UNITS)
    units.update(answered="1", objective="1", objective_name="text", solver_status="text",
                 max_constraint_violation="1")
    return {k: (units[k], _COUPLED_DESCRIPTIONS.get(k, "")) for k in units}


def check_gait_options(biped_cfg: Any, tls: Sequence[float], pelvis: Sequence[str]) -> None:
    """Refuse, before anything runs, step lengths ``tls`` (m) the walker ``biped_cfg``'s
    legs cannot reach and a ``pelvis`` model its config cannot build (InputError)."""
    from coretray_cli.gait.problem import check_step_lengths

    check_step_lengths(biped_cfg, list(tls))
    if "torso" in pelvis and getattr(biped_cfg.pelvis, "torso", None) is None:
        raise InputError("the torso pelvis model needs a pelvis.torso block (mass, length, inertia) in "
                         "the walker config", field="gait.pelvis")


def solve_gaits(ps_path: str | Path, biped_cfg: Any, tls: Sequence[float], options: dict,
                out: str | Path | None = None, command: str | None = None) -> list[dict]:
    """Solve the gait sweep over ``tls`` (m) for the PS in ``ps_path``.

    Parameters
    ----------
    ps_path : the design's ``fit-ps`` artifact.
    biped_cfg : the walker (:class:`~coretray_cli.config.biped.BipedConfig`).
    tls : step lengths TL (m), solved as one warm-started sweep.
    options : :meth:`GaitOptions.solver_options <coretray_cli.sweep.spec.GaitOptions>` plus
        ``pelvis`` (level | bisecting | torso) and ``step_time`` (cycle | free | s).
    out : where to write the ``solve-gait`` artifact (None: not written).
    command : the command line recorded in the artifact.

    Returns one row per TL with the keys of :data:`GAIT_COLUMNS` (SI units).
    """
    from coretray_cli.gait.problem import GaitProblem, Timing
    from coretray_cli.gait.ps import load_ps
    from coretray_cli.gait.refine import MeshRefinement
    from coretray_cli.gait.stage import run_solve_gait

    ps = load_ps(ps_path)
    step_time = options["step_time"]
    if step_time == "cycle" and not ps.cycle_duration > 0:
        raise InputError("step_time cycle needs the PS's cycle_duration, and this artifact has none",
                         file=ps_path, field="cycle_duration")
    problem = GaitProblem(biped_cfg, ps, pelvis=options["pelvis"], objective=options["objective"],
                          ps_tolerance=options["ps_tolerance"],
                          timing=Timing(step_time, options["phase"], options["steps_per_cycle"]),
                          mount=options["mount"], valid_strikes=not options["paper_constraints"],
                          single_swing=not options["multi_swing"], impact=options["impact"])
    refinement = MeshRefinement(tol=options["defect_tol"],
                                max_intervals=max(options["max_intervals"], options["intervals"]))
    run = run_solve_gait(problem, list(tls), n_intervals=options["intervals"],
                         start=options["sweep_start"], ps_path=str(ps_path), refinement=refinement,
                         controls=options["controls"], second_pass=options["second_pass"],
                         elastic=options["elastic"])
    if out is not None:
        from coretray_cli.io.artifacts import write_artifact

        write_artifact(out, "solve-gait", run.datasets(), attrs=run.attrs(),
                       group_attrs=run.group_attrs(), config=biped_cfg, inputs=[ps_path],
                       command=command)
    rows = []
    for s in sorted(run.solutions, key=lambda s: s.TL):
        row = dict(run.summary_row(s))
        row.update(objective=s.objective, objective_name=problem.objective_name,
                   solver_status=s.solver_status,
                   max_constraint_violation=s.max_constraint_violation)
        rows.append({k: _plain(row.get(k, float("nan"))) for k in GAIT_COLUMNS})
    return rows


def _plain(value: Any) -> Any:
    """A Python bool, int, float or str (numpy scalars converted) for the row."""
    if hasattr(value, "item"):
        value = value.item()
    return value


def solve_coupled_gaits(tray_cfg: Any, biped_cfg: Any, tls: Sequence[float], options: dict,
                        out: str | Path | None = None, command: str | None = None,
                        tray_path: str | Path | None = None) -> list[dict]:
    """Solve the coupled walker's gait sweep over ``tls`` (m) for the tray ``tray_cfg`` (as
    ``coretray solve-gait --tray``).

    Parameters
    ----------
    tray_cfg : the design's tray (:class:`~coretray_cli.config.tray.TrayConfig`) with its
        ``motor`` block.
    biped_cfg : the walker (:class:`~coretray_cli.config.biped.BipedConfig`).
    tls : step lengths TL (m), solved as one warm-started sweep.
    options : :meth:`GaitOptions.solver_options("coupled")
        <coretray_cli.sweep.spec.GaitOptions.solver_options>` plus ``pelvis`` (level |
        bisecting | torso) and ``step_time`` (free | s).
    out : where to write the ``solve-gait`` artifact (None: not written).
    command : the command line recorded in the artifact.
    tray_path : the design's tray config file, recorded as the artifact's input.

    Returns one row per TL with the keys of :func:`coupled_columns` (SI units): a TL
    without a checked gait has its elastic answer when ``options['elastic']``.
    """
    from coretray_cli.coupled.problem import CoupledGaitProblem
    from coretray_cli.coupled.stage import run_coupled_gait
    from coretray_cli.gait.refine import MeshRefinement

    problem = CoupledGaitProblem(biped_cfg, tray_cfg, pelvis=options["pelvis"],
                                 objective=options["objective"], step_time=options["step_time"],
                                 hip_torque=options["hip_torque"],
                                 impact=options["impact"] or "locked_tilt",
                                 valid_strikes=not options["paper_constraints"],
                                 single_swing=not options["multi_swing"])
    refinement = MeshRefinement(tol=options["defect_tol"],
                                max_intervals=max(options["max_intervals"], options["intervals"]))
    run = run_coupled_gait(problem, list(tls), n_intervals=options["intervals"],
                           start=options["sweep_start"], tray_path=str(tray_path or ""),
                           refinement=refinement, controls=options["controls"],
                           second_pass=options["second_pass"], elastic=options["elastic"])
    if out is not None:
        from coretray_cli.io.artifacts import write_artifact

        write_artifact(out, "solve-gait", run.datasets(), attrs=run.attrs(),
                       group_attrs=run.group_attrs(), config={"biped": biped_cfg, "tray": tray_cfg},
                       inputs=[tray_path] if tray_path else [], command=command)
    columns = coupled_columns()
    rows = []
    for s in sorted(run.solutions, key=lambda s: s.TL):
        row = dict(run.summary_row(s))
        row.update(answered=run.answered(s), objective=s.objective,
                   objective_name=problem.objective_name, solver_status=s.solver_status,
                   max_constraint_violation=s.max_constraint_violation)
        rows.append({k: _plain(row.get(k, float("nan"))) for k in columns})
    return rows
