"""The sweep's one door into :mod:`coretray_cli.gait`: a design's TL sweep from its PS.

Every call into the gait solver goes through :func:`solve_gaits`, so that a change of
the gait API (pelvis models, the ball's own clock, the elastic answer of an infeasible
step length) is made here and nowhere else in the sweep. The options arrive as the plain
mapping of :class:`~coretray_cli.sweep.spec.GaitOptions` (validated there) plus the
design's ``pelvis`` and ``step_time``.

What this version of ``solve-gait`` offers, and so what is refused here with a clear
message: the ``level`` pelvis only, the ball's phase 0 at the strike (``phase`` unset or
0), one step per round trip of the ball; ``ps_deviation_needed`` is NaN in every row.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

from coretray_cli.errors import InputError

#: Columns of each (design, TL) row that come from the gait solve: units, description.
GAIT_COLUMNS = {
    "TL": ("m", "step length"),
    "feasible": ("1", "Ipopt found a gait"),
    "strikes_valid": ("1", "the heel strike is physically valid"),
    "swing_valid": ("1", "one forward swing per step"),
    "valid": ("1", "feasible, valid strikes and one forward swing"),
    "t_f": ("s", "step time"),
    "objective": ("1", "the solve's objective value (its units depend on the objective)"),
    "peak_u1": ("N m", "largest |u1|, hip torque"),
    "peak_u2": ("N", "largest |u2|, rail force"),
    "min_FN": ("N", "smallest normal ground force"),
    "local_defect": ("rad, rad/s (m, m/s)", "largest interval defect re-integrated by DOP853"),
    "n_intervals": ("1", "collocation intervals of the final mesh"),
    "iterations": ("1", "Ipopt iterations"),
    "solver_status": ("text", "Ipopt's return status"),
    "max_constraint_violation": ("1", "largest constraint violation (mixed units)"),
    "ps_deviation_needed": ("m", "smallest max |d_t - d_t_des| for which a gait exists "
                                 "(infeasible TL; NaN when not computed)"),
    "solve_time_s": ("s", "Ipopt's time for this TL"),
}


def _step_time(value: Any, cycle_duration: float, source: str) -> float | None:
    """t_f fixed (s) or None (free) from ``cycle | free | seconds``."""
    if value == "free":
        return None
    if value == "cycle":
        if not (math.isfinite(cycle_duration) and cycle_duration > 0):
            raise InputError("the PS has no cycle duration for step_time: cycle", file=source,
                             field="cycle_duration")
        return float(cycle_duration)
    return float(value)


def with_pelvis(biped_cfg: Any, pelvis: str) -> Any:
    """The walker config with its ``pelvis.model`` set to ``pelvis`` (validated again: the
    torso model needs the config's torso block)."""
    if "pelvis" not in type(biped_cfg).model_fields:
        return biped_cfg
    from coretray_cli.config.base import parse_config

    data = biped_cfg.model_dump(mode="json")
    data["pelvis"]["model"] = pelvis
    return parse_config(data, type(biped_cfg), source="biped")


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
    from coretray_cli.gait.problem import GaitProblem
    from coretray_cli.gait.ps import load_ps
    from coretray_cli.gait.refine import MeshRefinement
    from coretray_cli.gait.solve import run_solve_gait

    pelvis = options.get("pelvis", "level")
    if pelvis != "level":
        raise InputError(f"pelvis {pelvis!r} is not available in this version of solve-gait "
                         f"(only 'level', the externally supported rail)", field="gait.pelvis")
    phase = options.get("phase")
    if phase not in (None, 0, 0.0):
        raise InputError(f"phase {phase!r} is not available in this version of solve-gait "
                         f"(the ball's phase at the strike is 0)", field="gait.phase")
    if options.get("steps_per_cycle", 1) != 1:
        raise InputError("steps_per_cycle other than 1 is not available in this version of "
                         "solve-gait", field="gait.steps_per_cycle")
    biped_cfg = with_pelvis(biped_cfg, pelvis)
    ps = load_ps(ps_path)
    fixed = _step_time(options.get("step_time", "free"), ps.cycle_duration, str(ps_path))
    problem = GaitProblem(biped_cfg, ps, objective=options["objective"],
                          ps_tolerance=options["ps_tolerance"], step_time=fixed,
                          valid_strikes=not options["paper_constraints"],
                          single_swing=not options["multi_swing"], impact=options["impact"])
    refinement = MeshRefinement(tol=options["defect_tol"],
                                max_intervals=max(options["max_intervals"], options["intervals"]))
    run = run_solve_gait(problem, list(tls), n_intervals=options["intervals"],
                         start=options["sweep_start"], ps_path=str(ps_path),
                         refinement=refinement, controls=options["controls"],
                         improve=options["second_pass"])
    if out is not None:
        from coretray_cli.io.artifacts import write_artifact

        write_artifact(out, "solve-gait", run.datasets(), attrs=run.artifact_attrs(),
                       group_attrs=run.group_attrs(), config=biped_cfg, inputs=[ps_path],
                       command=command)
    rows = []
    for s in sorted(run.solutions, key=lambda s: s.TL):
        row = dict(s.summary_row)
        row.update(valid=s.physically_valid, objective=s.objective, solver_status=s.solver_status,
                   max_constraint_violation=s.max_constraint_violation)
        rows.append({k: _plain(row.get(k, float("nan"))) for k in GAIT_COLUMNS})
    return rows


def _plain(value: Any) -> Any:
    """A Python bool, int, float or str (numpy scalars converted) for the row."""
    if hasattr(value, "item"):
        value = value.item()
    return value
