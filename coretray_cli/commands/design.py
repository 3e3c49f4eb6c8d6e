"""The `coretray design` command: the tray (geometry and tilt profile) that makes the walker walk."""

from __future__ import annotations

from pathlib import Path

import typer

DEFAULT_BIPED = Path("configs/biped/paper.yaml")


def _pair(text: str | None, option: str, scale: float = 1.0) -> tuple[float, float] | None:
    """``"lo,hi"`` as two increasing finite numbers (times ``scale``), or None."""
    import math

    from coretray_cli.errors import InputError
    if text is None:
        return None
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"expected two numbers lo,hi, got {text!r}", field=option) from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise InputError("bounds must be finite", field=option)
    if not lo < hi:
        raise InputError(f"the lower bound {lo:g} must be below the upper bound {hi:g}", field=option)
    return lo * scale, hi * scale


def _step_times(text: str) -> list:
    """``free``, seconds, or a list of them."""
    from coretray_cli.commands.coupled_gait import parse_coupled_step_time
    out = [parse_coupled_step_time(v) for v in text.split(",") if v.strip()]
    if not out:
        from coretray_cli.errors import InputError
        raise InputError("give free or one or more step times (s)", field="--step-time")
    return out


def design(
    tray: Path = typer.Option(..., "--tray", help="Template tray config YAML with a motor block: the ball and the "
                                                  "motor of the design, and its starting geometry."),
    biped: Path = typer.Option(DEFAULT_BIPED, "--biped", help="Biped config YAML (SI units)."),
    tl: str = typer.Option(..., "--tl", help="Step length(s) TL (m): a value, a list a,b,c or start:stop:step; "
                                             "one design row per TL and step time."),
    step_time: str = typer.Option("free", "--step-time",
                                  help="Step time(s) t_f: free (within the biped's step_time bounds, s) or seconds, "
                                       "or a list of them (e.g. 0.9,1.2: a stroll and a trudge)."),
    free: str = typer.Option("R,alpha,mount", "--free",
                             help="Tray parameters to design: some of R (path radius, m), alpha (rail angle "
                                  "alpha(theta) as a cosine series, rad), mount (offset of the tilt axis's x = 0 "
                                  "ahead of the hip, m)."),
    r_bounds: str = typer.Option("0.03,0.3", "--R-bounds", help="Bounds of R: lo,hi (m)."),
    alpha_bounds_deg: str = typer.Option("10,60", "--alpha-bounds-deg",
                                         help="Bounds of alpha(theta) on the tray's whole theta range: lo,hi (deg)."),
    mount_bounds: str = typer.Option(None, "--mount-bounds",
                                     help="Bounds of the mount offset: lo,hi (m); default the biped's d_t range."),
    alpha_terms: int = typer.Option(3, "--alpha-terms", min=1,
                                    help="Cosine terms of alpha(theta) = a_0 + a_1 cos(theta) + ... (count)."),
    objective: str = typer.Option("effort", "--objective",
                                  help="effort (default: the hip's integral of u1^2, N^2 m^2 s, plus a small "
                                       "tilt-motor term), electrical (the tilt motor's drawn electrical energy, J) "
                                       "or fastest (the shortest step, s; needs --step-time free)."),
    hip_torque: str = typer.Option("bounded", "--hip-torque",
                                   help="bounded (the biped's hip-torque bounds, N m) or none (passive legs, the "
                                        "tray the only actuator, level ground; without a gait: the smallest hip "
                                        "torque bound, N m, that admits one, with its design)."),
    pelvis: str = typer.Option(None, "--pelvis", help="level, bisecting or torso (default: the biped's)."),
    intervals: int = typer.Option(32, "--intervals", min=2, help="Collocation intervals per step (count)."),
    defect_tol: float = typer.Option(1e-3, "--defect-tol",
                                     help="Tolerance of each gait's local_defect (rad, rad/s); 0 disables mesh "
                                          "refinement."),
    shared_geometry: bool = typer.Option(False, "--shared-geometry",
                                         help="One tray for all rows (a tilt profile per row) instead of one tray "
                                              "per row."),
    locked: bool = typer.Option(True, "--locked-baseline/--no-locked-baseline",
                                help="Also solve the walker with the ball locked at the hip (same total mass, "
                                     "objective, TL and step time) for the hip-effort ratio."),
    output: Path = typer.Option(..., "-o", "--output", help="Output folder: design.h5, tray.yaml, tilt.csv "
                                                            "(one tray_<row>.yaml and tilt_<row>.csv per row when "
                                                            "there are several)."),
) -> None:
    """Design the tray's geometry and tilt profile for given step lengths and step times."""
    import math

    from coretray_cli.commands.common import progress_bar
    from coretray_cli.commands.coupled_gait import require_motor, resolve_biped
    from coretray_cli.commands.parsing import parse_tl
    from coretray_cli.config.biped import load_biped
    from coretray_cli.config.tray import load_tray
    from coretray_cli.coupled.design import run_design, run_shared_design
    from coretray_cli.coupled.problem import DesignBounds
    from coretray_cli.errors import InputError
    from coretray_cli.gait.problem import check_step_lengths
    from coretray_cli.gait.refine import MeshRefinement

    tls = parse_tl(tl)
    sts = _step_times(step_time)
    names = [v.strip() for v in free.split(",") if v.strip()]
    if objective not in ("effort", "electrical", "fastest"):
        raise InputError(f"expected effort, electrical or fastest, got {objective!r}", field="--objective")
    if objective == "fastest" and any(not isinstance(s, str) for s in sts):
        raise InputError("the fastest step needs a free step time", field="--step-time")
    if not defect_tol >= 0:
        raise InputError("must be >= 0 (rad, rad/s)", field="--defect-tol")
    bounds = DesignBounds(R=_pair(r_bounds, "--R-bounds"), alpha=_pair(alpha_bounds_deg, "--alpha-bounds-deg",
                                                                      math.pi / 180.0),
                          mount=_pair(mount_bounds, "--mount-bounds"), alpha_terms=alpha_terms)
    biped = resolve_biped(biped)
    cfg = load_biped(biped)
    tray_cfg = load_tray(tray)
    require_motor(tray_cfg, tray)
    check_step_lengths(cfg, tls)
    if output.exists() and not output.is_dir():
        raise InputError("exists and is not a folder", file=output)
    validate(cfg, tray_cfg, names, bounds, objective, hip_torque, pelvis, sts, tray)
    refinement = MeshRefinement(tol=defect_tol)
    n_rows = len(tls) * len(sts)
    with progress_bar("designing trays", n_rows) as advance:
        kw = dict(free=names, bounds=bounds, objective=objective, hip_torque=hip_torque, pelvis=pelvis,
                  n_intervals=intervals, refinement=refinement, locked_baseline=locked, progress=advance)
        run = run_shared_design(cfg, tray_cfg, tls, sts, **kw) if shared_geometry else \
            run_design(cfg, tray_cfg, tls, sts, **kw)
    write_design(run, output, cfg, tray_cfg, [biped, tray])
    report_design(run, output)


def validate(cfg, tray_cfg, free, bounds, objective, hip_torque, pelvis, sts, tray_path) -> None:
    """Build the design problem once per step time, so that bad options fail before anything is solved.

    ``cfg`` and ``tray_cfg`` the biped and tray configs (``tray_path`` the tray's file, named in its
    errors), ``free``, ``bounds``, ``objective``, ``hip_torque``, ``pelvis`` the design's options and
    ``sts`` every step time (s or "free")."""
    from coretray_cli.coupled.problem import CoupledGaitProblem
    from coretray_cli.errors import InputError
    try:
        for st in sts:
            CoupledGaitProblem(cfg, tray_cfg, pelvis=pelvis, objective=objective, step_time=st,
                               hip_torque=hip_torque, free=frozenset(free), bounds=bounds)
    except InputError as exc:
        if exc.field in ("tray.R", "motor", "gravity"):
            exc = InputError(exc.reason, file=tray_path, field=exc.field)
        raise exc from None
    if not free:
        raise InputError("name at least one of R, alpha, mount", field="--free")


def write_design(run, output: Path, cfg, tray_cfg, inputs) -> None:
    """``design.h5``, the designed tray config(s) and tilt profile(s), each written atomically."""
    from coretray_cli.coupled.bench import tilt_csv_text, tray_yaml_text
    from coretray_cli.io.atomic import write_text_atomic
    from coretray_cli.coupled.design import design_datasets, design_group_attrs, row_label
    from coretray_cli.io.artifacts import write_artifact

    output.mkdir(parents=True, exist_ok=True)
    rows = [r for r in run.rows if r.tray is not None]
    single = len(run.rows) == 1 or run.shared_geometry
    files = []
    for r in rows:
        suffix = "" if len(run.rows) == 1 else f"_{row_label(r)}"
        head = (f"Designed by coretray design from {tray_cfg.name} for TL = {r.TL:g} m, step time "
                f"{r.gait.t_f:.4g} s ({'one tray for every row' if run.shared_geometry else 'this row'}).\n"
                f"R = {r.tray.tray.R:.4f} m, mount_offset = {r.tray.mount_offset:.4f} m, alpha = cosine "
                f"coefficients (rad).")
        if not (single and files):
            name = "tray.yaml" if single else f"tray{suffix}.yaml"
            write_text_atomic(output / name, tray_yaml_text(r.tray, head))
            files.append(name)
        t, phi = r.profile
        write_text_atomic(output / f"tilt{suffix}.csv",
                          tilt_csv_text(t, phi, f"tilt profile phi(t) (rad) over {len(t) - 1} samples: play with "
                                                f"simulate-tray --tray {files[-1]} --tilt tilt{suffix}.csv"))
    from coretray_cli.commands.coupled_gait import solved_biped
    resolved = solved_biped(cfg, run.designer.pelvis or cfg.pelvis.model)     # the pelvis model the run used
    write_artifact(output / "design.h5", "design", design_datasets(run), attrs=design_attrs(run),
                   group_attrs=design_group_attrs(run), config={"biped": resolved, "tray": tray_cfg}, inputs=inputs)


def design_attrs(run) -> dict:
    """File attributes of design.h5 of ``run``: the options, the bounds (m, deg), the counts, the times (s)
    and the re-solve's tolerances (relative; N^2 m^2 s; rad)."""
    from coretray_cli.coupled.design import RESOLVE_ANGLE_TOL, RESOLVE_EFFORT_FLOOR, RESOLVE_TOL
    d = run.designer
    b = d.bounds
    return {"objective": d.objective, "hip_torque": d.hip_torque, "free": sorted(d.free),
            "R_bounds": list(b.R), "alpha_bounds_deg": [float(v) * 180.0 / 3.141592653589793 for v in b.alpha],
            "mount_bounds": list(b.mount) if b.mount else list(d.cfg.bounds.d_t), "alpha_terms": b.alpha_terms,
            "shared_geometry": run.shared_geometry, "n_rows": len(run.rows),
            "n_valid": sum(r.valid(d.refinement) for r in run.rows), "elapsed_s": run.elapsed_s,
            "build_time_s": d.build_time_s, "n_intervals": d.method.n_intervals,
            "resolve_tolerance": RESOLVE_TOL, "resolve_effort_floor": RESOLVE_EFFORT_FLOOR,
            "resolve_angle_tolerance": RESOLVE_ANGLE_TOL,
            "bench": "simulate-tray of the designed tray and tilt profile on a fixed bench: for comparison "
                     "(the walker's ball also feels the hip's acceleration and the pelvis's pitch)"}


def report_design(run, output: Path) -> None:
    """Print the design table and what it says."""
    import numpy as np
    from rich.table import Table

    from coretray_cli.commands.common import console, info, warn
    from coretray_cli.errors import NoSolutionError
    d = run.designer
    table = Table(title=f"design from {d.tray.name}: objective {d.objective}, hip {d.hip_torque}, free "
                        f"{', '.join(sorted(d.free))}")
    for col in ("TL (m)", "t_f (s)", "design", "R (m)", "mount (m)", "alpha (deg)", "hip effort", "template",
                "locked ball", "ratio", "theta (deg)", "tilt work (J)", "tau RMS (N m)", "P_el (W)", "re-solve"):
        table.add_column(col, justify="right")
    for r, t in zip(run.rows, run.table()):
        ok = "yes" if t["valid"] else ("[red]no[/red]" if r.gait is None else "[red]fails a check[/red]")
        ratio = t["ratio_to_locked"]
        rtxt = "-" if not np.isfinite(ratio) else (f"{ratio:.3g}" + (" (no help)" if ratio >= 1 else ""))
        table.add_row(f"{t['TL']:.3f}", f"{t['t_f']:.3f}", ok, f"{t['R']:.3f}", f"{t['mount']:.3f}",
                      f"{t['alpha_min_deg']:.0f}..{t['alpha_max_deg']:.0f}", f"{t['hip_effort']:.3g}",
                      f"{t['template_hip_effort']:.3g}", f"{t['locked_hip_effort']:.3g}", rtxt,
                      f"{t['theta_min_deg']:.0f}..{t['theta_max_deg']:.0f}", f"{t['tilt_work']:.3g}",
                      f"{t['rms_tilt_torque']:.2f}", f"{t['mean_electrical_power']:.2f}",
                      "agrees" if t["resolve_agrees"] else "[red]differs[/red]")
    console.print(table)
    for r, t in zip(run.rows, run.table()):
        for note in r.notes:
            warn(f"TL = {r.TL:g} m: {note}")
        if np.isfinite(t["ratio_to_locked"]) and t["ratio_to_locked"] >= 1:
            info(f"TL = {r.TL:g} m: the tray does not help here: the hip works {t['ratio_to_locked']:.3g} times as "
                 "hard as with the ball locked at the hip")
    n_ok = sum(r.valid(d.refinement) or (r.elastic is not None and r.elastic.found) for r in run.rows)
    info(f"{sum(r.valid(d.refinement) for r in run.rows)}/{len(run.rows)} rows have a designed tray whose coupled "
         f"gait passes every check; wrote {output} ({run.elapsed_s:.0f} s)")
    if n_ok < len(run.rows):
        raise NoSolutionError(f"{len(run.rows) - n_ok} design rows have no answer (see the table; wrote {output})",
                              field="--tl")


def register(app: typer.Typer) -> None:
    """Add ``design`` to the app."""
    app.command("design", help="Design the tray for the walker: its geometry (R, alpha(theta), mount) and tilt "
                               "profile for given step lengths and step times, with the coupled gait, the checks "
                               "of the answer (re-solve, bench run) and the hip effort against the ball locked "
                               "at the hip.")(design)
