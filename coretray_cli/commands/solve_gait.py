"""The `coretray solve-gait` command: periodic gaits of the pelvis-mass walker (eq. 5, docs/model.md, pelvis models and timing)."""

from __future__ import annotations

from pathlib import Path

import typer

from coretray_cli.commands.parsing import parse_phase, parse_step_time, parse_tl
from coretray_cli.gait.defaults import (DEFAULT_DEFECT_TOL, DEFAULT_INTERVALS, IMPROVE_MARGIN, IMPROVE_TRIGGER,
                                        MAX_INTERVALS, SWEEP_START)

DEFAULT_BIPED = Path("configs/biped/paper.yaml")
CHECKOUT = Path(__file__).resolve().parents[2]


def solve_gait(
    tl: str = typer.Option(..., "--tl", help="Step length TL (m): a value, a list a,b,c or a sweep "
                                             "start:stop:step (stop included), e.g. 0.01:0.45:0.01."),
    ps: str = typer.Option(None, "--ps", help="fit-ps artifact with the pelvis path PS (m over phase s); "
                                              "default: the bundled sample run's; 'none': no tray, the mass "
                                              "held at the mount offset (the plain actuated compass gait)."),
    biped: Path = typer.Option(DEFAULT_BIPED, "--biped", help="Biped config YAML (Table II; SI units)."),
    output: Path = typer.Option(..., "-o", "--output", help="Output artifact (.h5)."),
    pelvis: str = typer.Option(None, "--pelvis",
                               help="What holds the pelvis mass's rail (docs/model.md, pelvis models): bisecting (a "
                                    "bisecting-hip mechanism), torso (a torso link with two hip torques) or "
                                    "level (the paper's: held level by an external support, reported as "
                                    "support_moment, N m); default: the config's pelvis.model."),
    step_time: str = typer.Option("cycle", "--step-time",
                                  help="Step time t_f: cycle (default: the ball's own clock, the PS's "
                                       "cycle_duration per steps-per-cycle, s), free (within the config's "
                                       "step_time bounds: the paper's re-timed variant) or seconds."),
    phase: str = typer.Option("free", "--phase",
                              help="The ball's phase s_0 at the strike: free (default; needs a periodic PS) or "
                                   "a value in [0, 1) (1: dimensionless phase of the round trip)."),
    mount: str = typer.Option("config", "--mount",
                              help="Mount offset (m, rail position of the tray's x = 0): config (the biped "
                                   "config's mount_offset) or free (within the rail's d_t range)."),
    steps_per_cycle: int = typer.Option(1, "--steps-per-cycle",
                                        help="Steps per round trip of the ball (count): 1, or 2 (a stride: "
                                             "each step half the round trip, periodic over the pair)."),
    objective: str = typer.Option("auto", "--objective",
                                  help="auto (default: effort when t_f is fixed, fastest when free), fastest "
                                       "(shortest t_f in s plus a small regulariser), effort (integral of "
                                       "the squared hip torque(s) and rail force, N^2 m^2 s and N^2 s, plus "
                                       "a small input-rate term), regularised (small normalised effort) or "
                                       "feasibility (the paper's constant J)."),
    ps_tolerance: float = typer.Option(0.0, "--ps-tolerance",
                                       help="Allowed deviation |d_t - d_t_des| (m); 0 prescribes d_t exactly."),
    elastic: bool = typer.Option(True, "--elastic/--no-elastic",
                                 help="For a step length without a gait, find ps_deviation_needed: the "
                                      "smallest --ps-tolerance (m) for which a checked gait exists, and the "
                                      "constraints that are active there."),
    paper_constraints: bool = typer.Option(False, "--paper-constraints",
                                           help="Solve eq. (5) as printed, without the physically-valid "
                                                "heel-strike constraints (they are still checked)."),
    multi_swing: bool = typer.Option(False, "--multi-swing",
                                     help="Drop the one-forward-swing-per-step constraint (the swing foot may "
                                          "then swing back and forth past the stance foot; still checked)."),
    impact: str = typer.Option(None, "--impact", help="locked_rail or free_rail (default: the config's)."),
    intervals: int = typer.Option(DEFAULT_INTERVALS, "--intervals", min=2,
                                  help="Collocation intervals N per step (count); each has a midpoint, so a "
                                       "step has 2N + 1 samples."),
    controls: str = typer.Option("linear", "--controls",
                                 help="Inputs between collocation points: linear (default; the midpoint "
                                      "value is the mean of its nodes) or quadratic (free midpoint values, "
                                      "which can chatter against the nodes where a state constraint is "
                                      "active)."),
    defect_tol: float = typer.Option(DEFAULT_DEFECT_TOL, "--defect-tol",
                                     help="Tolerance of each gait's local_defect (rad, rad/s; m, m/s where d_t "
                                          "is a state): a feasible gait above it is solved again on a mesh "
                                          "refined where the defect is; 0 disables refinement."),
    max_intervals: int = typer.Option(MAX_INTERVALS, "--max-intervals", min=2,
                                      help="Largest refined mesh (intervals, count)."),
    cold: bool = typer.Option(False, "--cold", help="Solve each TL from a cold guess (no warm start)."),
    second_pass: bool = typer.Option(True, "--second-pass/--no-second-pass",
                                     help="After a warm sweep, re-solve each step length from a neighbour "
                                          f"whose objective is lower by more than {IMPROVE_TRIGGER:.0%} (or "
                                          "where it has no gait) and keep the answer if it is better by more "
                                          f"than {IMPROVE_MARGIN:.0%}."),
    sweep_start: float = typer.Option(SWEEP_START, "--sweep-start", help="TL (m) a sweep starts from (cold)."),
    tray: Path = typer.Option(None, "--tray",
                              help="Tray config YAML with a motor block: solve the coupled walker instead, the "
                                   "ball rolling in the tray on the pelvis (no PS; t_f free within the biped's "
                                   "bounds unless --step-time gives seconds; --impact locked_tilt|free_tilt; "
                                   "--objective auto|effort|electrical|fastest)."),
    hip_torque: str = typer.Option("bounded", "--hip-torque",
                                   help="With --tray: bounded (the biped's hip-torque bounds, N m) or none "
                                        "(passive legs, the tilt motor the only actuator)."),
) -> None:
    """Solve periodic gaits of the pelvis-mass compass walker for given step lengths."""
    if tray is not None:
        from coretray_cli.commands.coupled_gait import solve_coupled
        if ps is not None:
            from coretray_cli.errors import InputError
            raise InputError("give either --ps or --tray: the coupled walker's ball follows no path", field="--ps")
        return solve_coupled(tl=tl, tray=tray, biped=biped, output=output, pelvis=pelvis, step_time=step_time,
                             objective=objective, hip_torque=hip_torque, impact=impact, intervals=intervals,
                             controls=controls, defect_tol=defect_tol, max_intervals=max_intervals, cold=cold,
                             second_pass=second_pass, sweep_start=sweep_start, elastic=elastic,
                             paper_constraints=paper_constraints, multi_swing=multi_swing,
                             other={"--phase": (phase, "free"), "--mount": (mount, "config"),
                                    "--steps-per-cycle": (steps_per_cycle, 1), "--ps-tolerance": (ps_tolerance, 0.0)})
    if hip_torque != "bounded":
        from coretray_cli.errors import InputError
        raise InputError("only with --tray (the pelvis-mass walker's hip is its main actuator)", field="--hip-torque")
    from coretray_cli.commands.common import progress_bar
    from coretray_cli.config.biped import load_biped
    from coretray_cli.errors import InputError, NoSolutionError
    from coretray_cli.gait.collocation import CONTROLS
    from coretray_cli.gait.problem import GaitProblem, Timing, check_step_lengths
    from coretray_cli.gait.ps import load_ps, resolve_ps_path
    from coretray_cli.gait.refine import MeshRefinement
    from coretray_cli.gait.stage import run_solve_gait
    from coretray_cli.io.artifacts import write_artifact

    tls = parse_tl(tl)
    st = parse_step_time(step_time)
    ph = parse_phase(phase)
    if controls not in CONTROLS:
        raise InputError(f"expected one of {', '.join(CONTROLS)}", field="--controls")
    if not defect_tol >= 0:
        raise InputError("must be >= 0 (rad, rad/s, m, m/s)", field="--defect-tol")
    if biped == DEFAULT_BIPED and not biped.exists() and (CHECKOUT / DEFAULT_BIPED).exists():
        biped = CHECKOUT / DEFAULT_BIPED
    cfg = load_biped(biped)
    check_step_lengths(cfg, tls)
    inputs = [biped]
    if ps is not None and ps.strip().lower() == "none":
        if phase.strip().lower() != "free":
            raise InputError("--ps none has no ball, so no phase", field="--phase")
        if steps_per_cycle != 1:
            raise InputError("--ps none has no ball cycle to span", field="--steps-per-cycle")
        path, ps_file = None, None
        st = "free" if st == "cycle" else st
    else:
        ps_file, default = resolve_ps_path(ps)
        if default:
            _info(f"no --ps given: using the bundled sample PS {ps_file}")
        path = load_ps(ps_file)
        inputs.insert(0, ps_file)
        if st == "cycle" and not path.cycle_duration > 0:
            raise InputError("--step-time cycle needs the PS's cycle_duration, and this artifact has none; "
                             "give --step-time free or seconds", file=ps_file, field="cycle_duration")
    refinement = MeshRefinement(tol=defect_tol, max_intervals=max(max_intervals, intervals))
    problem = GaitProblem(cfg, path, pelvis=pelvis, objective=objective, ps_tolerance=ps_tolerance,
                          timing=Timing(st, ph, steps_per_cycle), mount=mount, valid_strikes=not paper_constraints,
                          single_swing=not multi_swing, impact=impact)
    with progress_bar("solving gaits", len(tls)) as advance:
        run = run_solve_gait(problem, tls, n_intervals=intervals, warm=not cold,
                             start=sweep_start, progress=advance,
                             ps_path=str(ps_file) if ps_file else "none", refinement=refinement,
                             controls=controls, second_pass=second_pass, elastic=elastic and path is not None)
    # the config as solved: the pelvis model the run used
    resolved = cfg.model_copy(update={"pelvis": cfg.pelvis.model_copy(update={"model": problem.pelvis_model})})
    write_artifact(output, "solve-gait", run, config=resolved, inputs=inputs)
    _report(run, output, paper_constraints, multi_swing)
    missing = [s.TL for s in run.solutions if not run.answered(s)]
    if missing:
        raise NoSolutionError(f"no gait and no elastic answer for TL = {', '.join(f'{t:g}' for t in missing)} m "
                              f"(see the summary; wrote {output})", field="--tl")


def _info(message: str) -> None:
    from coretray_cli.commands.common import info
    info(message)


def _report(run, output: Path, paper_constraints: bool, multi_swing: bool) -> None:
    """Print the summary table and the run's one-line findings."""
    from coretray_cli.commands.common import info, warn
    _print_summary(run)
    c = run.counts()
    p = run.problem
    info(f"{c['n_valid']}/{c['n_tl']} step lengths have a gait that passes every check (strikes, one swing, "
         f"local defect); {c['n_elastic']} more have an elastic answer ({c['n_elastic_verified']} verified); "
         f"{c['n_no_answer']} have no answer; wrote {output}")
    if p.pelvis_model == "level":
        warn("pelvis level: these gaits are externally supported (the level rail's support_moment, up to "
             f"{max((s.support_peak() for s in run.solutions if s.feasible), default=0.0):.2f} N m, is supplied "
             "by nothing on the walker)")
    valid = [s for s in run.solutions if run.valid(s)]
    if valid:
        tfs = [s.t_f for s in valid]
        info(f"checked gaits for TL {min(s.TL for s in valid):g}..{max(s.TL for s in valid):g} m, "
             f"t_f {min(tfs):.3g}..{max(tfs):.3g} s")
        if p.ps is not None:
            scales = [s.time_scale for s in valid]
            if max(abs(x - 1.0) for x in scales) > 1e-9:
                info(f"re-timed: the tray would have to move the ball {min(scales):.3g}..{max(scales):.3g} times "
                     f"faster than it does (time_scale = cycle_duration / (steps_per_cycle t_f))")
    for tl_, ans in sorted(run.elastic.items()):
        if ans.found:
            why = "; ".join(ans.active[:4]) + (" ..." if len(ans.active) > 4 else "")
            info(f"TL = {tl_:g} m: no gait; the mass would have to deviate {1000 * ans.ps_deviation_needed:.3g} mm "
                 f"from the tray's path ({'verified' if ans.verified else 'NOT verified'}); active: {why or '-'}")
    if run.second_pass and len(run.solutions) > 1 and run.sweep.improved:
        info(f"second pass ({run.sweep.improve_time_s:.1f} s): TL {', '.join(f'{t:g}' for t in run.sweep.improved)} m "
             "improved from a neighbour")
    if paper_constraints and c["n_strikes_valid"] < c["n_feasible"]:
        warn(f"{c['n_feasible'] - c['n_strikes_valid']} feasible gaits of eq. (5) as printed have strikes no "
             "real walker makes")
    if multi_swing and c["n_swing_valid"] < c["n_feasible"]:
        warn(f"{c['n_feasible'] - c['n_swing_valid']} feasible gaits swing the leg back and forth within a step")


def _print_summary(run) -> None:
    from rich.table import Table

    from coretray_cli.commands.common import console
    level = run.problem.pelvis_model == "level"
    table = Table(title=f"solve-gait: pelvis {run.problem.pelvis_model}, objective {run.problem.objective_name}")
    cols = ["TL (m)", "gait", "t_f (s)", "scale", "s_0", "|u_hip| max (N m)", "|u2| max (N)", "F_N min (N)",
            "defect", "N", "PS dev. needed (mm)", "active"]
    if level:
        cols.insert(8, "support max (N m)")
    for col in cols:
        table.add_column(col, justify="right")
    for s in run.solutions:
        r = run.summary_row(s)
        ans = run.elastic.get(s.TL)
        if r["valid"]:
            gait = "yes"
        elif not s.feasible:
            gait = f"[red]no: {s.solver_status}[/red]"
        else:
            gait = "[red]fails a check[/red]"
        dev = "-" if ans is None or not ans.found else \
            f"{1000 * ans.ps_deviation_needed:.3g}" + ("" if ans.verified else " (unverified)")
        act = "-" if ans is None else (", ".join(a.split(" (")[0] for a in ans.active[:3]) or "-")
        row = [f"{r['TL']:.3f}", gait, f"{r['t_f']:.3f}", f"{r['time_scale']:.3g}", f"{r['s_0']:.3f}",
               f"{r['peak_u1']:.2f}", f"{r['peak_u2']:.2f}", f"{r['min_FN']:.2f}", f"{s.local_defect:.1e}",
               str(s.n_intervals), dev, act]
        if level:
            row.insert(8, f"{r['support_moment_peak']:.2f}")
        table.add_row(*row)
    console.print(table)


def register(app: typer.Typer) -> None:
    """Add ``solve-gait`` to the app."""
    app.command("solve-gait", help="Periodic gaits of the pelvis-mass compass walker by Hermite-Simpson "
                                   "collocation and Ipopt, for one step length or a sweep; an elastic answer "
                                   "(how far the mass would have to leave the tray's path) where there is no "
                                   "gait.")(solve_gait)
