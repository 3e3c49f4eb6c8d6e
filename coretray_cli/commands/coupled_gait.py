"""``coretray solve-gait --tray``: periodic gaits of the coupled walker (the ball rolling in its tray on the pelvis)."""

from __future__ import annotations

from pathlib import Path

DEFAULT_BIPED = Path("configs/biped/paper.yaml")
CHECKOUT = Path(__file__).resolve().parents[2]


def resolve_biped(biped: Path) -> Path:
    """The bundled biped config when the default path is not found from here."""
    if biped == DEFAULT_BIPED and not biped.exists() and (CHECKOUT / DEFAULT_BIPED).exists():
        return CHECKOUT / DEFAULT_BIPED
    return biped


def parse_coupled_step_time(text: str):
    """``free`` (or solve-gait's default ``cycle``, which a tray on the walker does not have) or seconds."""
    from coretray_cli.commands.parsing import parse_step_time
    st = parse_step_time(text)
    return "free" if st == "cycle" else st


def require_motor(tray_cfg, path: Path) -> None:
    """A coupled stage needs the tray's motor block (InputError naming the file and key)."""
    from coretray_cli.errors import InputError
    if tray_cfg.motor is None:
        raise InputError("the coupled walker needs the tilt motor: add a motor block (gear_ratio, rated_torque, "
                         "peak_torque, no_load_speed, torque_constant, winding_resistance, rotor_inertia)",
                         file=path, field="motor")


def solved_biped(cfg, pelvis_model: str):
    """The biped config ``cfg`` as solved: its pelvis model set to ``pelvis_model`` (what --pelvis chose)."""
    return cfg.model_copy(update={"pelvis": cfg.pelvis.model_copy(update={"model": pelvis_model})})


def solve_coupled(*, tl: str, tray: Path, biped: Path, output: Path, pelvis, step_time: str, objective: str,
                  hip_torque: str, impact, intervals: int, controls: str, defect_tol: float, max_intervals: int,
                  cold: bool, second_pass: bool, sweep_start: float, elastic: bool, paper_constraints: bool,
                  multi_swing: bool, other: dict) -> None:
    """Parse, solve, write and report the coupled gaits (the options of ``solve-gait``)."""
    from coretray_cli.commands.common import progress_bar
    from coretray_cli.commands.parsing import parse_tl
    from coretray_cli.config.biped import load_biped
    from coretray_cli.config.tray import load_tray
    from coretray_cli.coupled.model import TILT_IMPACTS
    from coretray_cli.coupled.problem import CoupledGaitProblem
    from coretray_cli.coupled.stage import run_coupled_gait
    from coretray_cli.errors import InputError, NoSolutionError
    from coretray_cli.gait.collocation import CONTROLS
    from coretray_cli.gait.problem import check_step_lengths
    from coretray_cli.gait.refine import MeshRefinement
    from coretray_cli.io.artifacts import write_artifact

    for name, (value, default) in other.items():
        if value != default:
            raise InputError("does not apply to the coupled walker (--tray): its ball follows no path", field=name)
    tls = parse_tl(tl)
    st = parse_coupled_step_time(step_time)
    if controls not in CONTROLS:
        raise InputError(f"expected one of {', '.join(CONTROLS)}", field="--controls")
    if not defect_tol >= 0:
        raise InputError("must be >= 0 (rad, rad/s)", field="--defect-tol")
    impact = impact or "locked_tilt"
    if impact not in TILT_IMPACTS:
        raise InputError(f"with --tray, expected one of {', '.join(TILT_IMPACTS)}", field="--impact")
    biped = resolve_biped(biped)
    cfg = load_biped(biped)
    tray_cfg = load_tray(tray)
    require_motor(tray_cfg, tray)
    check_step_lengths(cfg, tls)
    problem = CoupledGaitProblem(cfg, tray_cfg, pelvis=pelvis, objective=objective, step_time=st,
                                 hip_torque=hip_torque, impact=impact, valid_strikes=not paper_constraints,
                                 single_swing=not multi_swing)
    refinement = MeshRefinement(tol=defect_tol, max_intervals=max(max_intervals, intervals))
    with progress_bar("solving coupled gaits", len(tls)) as advance:
        run = run_coupled_gait(problem, tls, n_intervals=intervals, warm=not cold, start=sweep_start,
                               progress=advance, tray_path=str(tray), refinement=refinement, controls=controls,
                               second_pass=second_pass, elastic=elastic)
    # the config as solved: the pelvis model the run used
    resolved = solved_biped(cfg, problem.pelvis_model)
    write_artifact(output, "solve-gait", run.datasets(), attrs=run.attrs(), group_attrs=run.group_attrs(),
                   config={"biped": resolved, "tray": tray_cfg}, inputs=[biped, tray])
    report_coupled(run, output)
    missing = [s.TL for s in run.solutions if not run.answered(s)]
    if missing:
        raise NoSolutionError(f"no coupled gait and no elastic answer for TL = "
                              f"{', '.join(f'{t:g}' for t in missing)} m (see the summary; wrote {output})",
                              field="--tl")


def report_coupled(run, output: Path) -> None:
    """Print the coupled summary table and the run's findings."""
    import numpy as np
    from rich.table import Table

    from coretray_cli.commands.common import console, info, warn
    p = run.problem
    m = p.motor
    table = Table(title=f"solve-gait --tray {p.tray.name}: pelvis {p.pelvis_model}, hip {p.hip_torque}, "
                        f"objective {p.objective_name}")
    for col in ("TL (m)", "gait", "t_f (s)", "|u_hip| max (N m)", "hip effort (N^2 m^2 s)", "tau max (N m)",
                "tau RMS (N m)", "phidot max (rad/s)", "P_el mean (W)", "theta (deg)", "phi (deg)", "defect", "N",
                "elastic", "active"):
        table.add_column(col, justify="right")
    for s in run.solutions:
        r = run.summary_row(s)
        ans = run.elastic.get(s.TL)
        gait = "yes" if r["valid"] else (f"[red]no: {s.solver_status}[/red]" if not s.feasible
                                         else "[red]fails a check[/red]")
        el = "-" if ans is None or not ans.found else \
            f"{ans.quantity.replace('_needed', '')} {ans.value:.3g}" + ("" if ans.verified else " (unverified)")
        act = "-" if ans is None else (", ".join(a.split(" (")[0] for a in ans.active[:3]) or "-")
        table.add_row(f"{r['TL']:.3f}", gait, f"{r['t_f']:.3f}", f"{r['peak_hip_torque']:.2f}",
                      f"{r['hip_effort']:.3g}", f"{r['peak_tilt_torque']:.2f}", f"{r['rms_tilt_torque']:.2f}",
                      f"{r['peak_tilt_rate']:.2f}", f"{r['mean_electrical_power']:.2f}",
                      f"{np.degrees(r['theta_min']):.0f}..{np.degrees(r['theta_max']):.0f}",
                      f"{np.degrees(r['phi_min']):.0f}..{np.degrees(r['phi_max']):.0f}", f"{s.local_defect:.1e}",
                      str(s.n_intervals), el, act)
    console.print(table)
    c = run.counts()
    info(f"tilt motor {m.name or '(unnamed)'}: {m.peak_tray_torque:.2f} N m peak, {m.rated_tray_torque:.2f} N m "
         f"rated at the tray, {m.max_tilt_rate:.2f} rad/s, {m.supply_voltage:.1f} V")
    info(f"{c['n_valid']}/{c['n_tl']} step lengths have a coupled gait that passes every check (strikes, one "
         f"swing, local defect, the tilt motor's limits); {c['n_elastic']} more have an elastic answer "
         f"({c['n_elastic_verified']} verified); {c['n_no_answer']} have no answer; wrote {output}")
    if p.pelvis_model == "level":
        warn("pelvis level: the tray's pitch is held by an external support (support_moment, up to "
             f"{max((s.support_peak() for s in run.solutions if s.feasible), default=0.0):.2f} N m)")
    for tl_, ans in sorted(run.elastic.items()):
        if ans.found:
            what = (f"a tilt motor {ans.value:.3g} times as strong" if ans.quantity == "tilt_motor_factor_needed"
                    else f"a hip torque of up to {ans.value:.3g} N m")
            info(f"TL = {tl_:g} m: no gait with this hardware; one needs {what} "
                 f"({'verified' if ans.verified else 'NOT verified'}); active: "
                 f"{'; '.join(ans.active[:4]) or '-'}")
