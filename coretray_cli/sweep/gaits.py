"""The sweep's one door into :mod:`coretray_cli.gait`: a design's TL sweep from its PS.

Every call into the gait solver goes through :func:`solve_gaits`, so that a change of
the gait API is made here and nowhere else in the sweep. The options arrive as the plain
mapping of :class:`~coretray_cli.sweep.spec.GaitOptions` (validated there) plus the
design's ``pelvis`` and ``step_time``; they are those of ``coretray solve-gait``.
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
