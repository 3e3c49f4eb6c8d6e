"""The `coretray solve-gait` command: periodic gaits of the pelvis-mass walker (eq. 5)."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from coretray_cli.commands.common import console, info, progress_bar, warn
from coretray_cli.config.biped import load_biped
from coretray_cli.errors import InputError, NoSolutionError
from coretray_cli.gait.collocation import CONTROLS, DEFAULT_INTERVALS
from coretray_cli.gait.problem import OBJECTIVES, GaitProblem
from coretray_cli.gait.ps import load_ps, resolve_ps_path
from coretray_cli.gait.refine import DEFAULT_DEFECT_TOL, MAX_INTERVALS, MeshRefinement
from coretray_cli.gait.solve import IMPROVE_MARGIN, IMPROVE_TRIGGER, parse_tl, run_solve_gait
from coretray_cli.io.artifacts import write_artifact

DEFAULT_BIPED = Path("configs/biped/paper.yaml")
CHECKOUT = Path(__file__).resolve().parents[2]


def solve_gait(
    tl: str = typer.Option(..., "--tl", help="Step length TL (m): a value, a list a,b,c or a sweep "
                                             "start:stop:step (stop included), e.g. 0.01:0.45:0.01."),
    ps: Path = typer.Option(None, "--ps", help="fit-ps artifact with the pelvis path PS (m over phase s); "
                                               "default: the bundled sample run's."),
    biped: Path = typer.Option(DEFAULT_BIPED, "--biped", help="Biped config YAML (Table II; SI units)."),
    output: Path = typer.Option(..., "-o", "--output", help="Output artifact (.h5)."),
    objective: str = typer.Option("fastest", "--objective",
                                  help="fastest (default: the shortest step time t_f in s, plus the small "
                                       "regulariser), regularised (small normalised effort of the free "
                                       "inputs, dimensionless s; pushes t_f to its upper bound), feasibility "
                                       "(the paper's constant J), or effort (integral of u1^2 + u2^2, "
                                       "N^2 m^2 s)."),
    ps_tolerance: float = typer.Option(0.0, "--ps-tolerance",
                                       help="Allowed deviation |d_t - d_t_des| (m); 0 prescribes d_t exactly."),
    step_time: str = typer.Option(None, "--step-time",
                                  help="Fix the step time t_f (s), or 'cycle' for the PS's cycle duration; "
                                       "default: free within the config's step_time bounds."),
    paper_constraints: bool = typer.Option(False, "--paper-constraints",
                                           help="Solve eq. (5) as printed, without the physically-valid "
                                                "heel-strike constraints (they are still checked)."),
    multi_swing: bool = typer.Option(False, "--multi-swing",
                                     help="Drop the one-forward-swing-per-step constraint (the swing foot may "
                                          "then swing back and forth past the stance foot; still checked)."),
    impact: str = typer.Option(None, "--impact", help="locked_rail or free_rail (default: the config's)."),
    intervals: int = typer.Option(DEFAULT_INTERVALS, "--intervals", min=2,
                                  help="Collocation intervals N (count); each has a midpoint, so the "
                                       "artifact has 2N + 1 samples per gait."),
    controls: str = typer.Option("linear", "--controls",
                                 help="Inputs between collocation points: linear (default; the midpoint "
                                      "value is the mean of its nodes) or quadratic (free midpoint values, "
                                      "which can chatter against the nodes where a state constraint is "
                                      "active)."),
    defect_tol: float = typer.Option(DEFAULT_DEFECT_TOL, "--defect-tol",
                                     help="Tolerance of each gait's local_defect (rad, rad/s; m, m/s with "
                                          "--ps-tolerance): a feasible gait above it is solved again on a mesh "
                                          "refined where the defect is, up to "
                                          f"{MAX_INTERVALS} intervals; 0 disables refinement."),
    max_intervals: int = typer.Option(MAX_INTERVALS, "--max-intervals", min=2,
                                      help="Largest refined mesh (intervals, count)."),
    cold: bool = typer.Option(False, "--cold", help="Solve each TL from the paper's guess (no warm start)."),
    second_pass: bool = typer.Option(True, "--second-pass/--no-second-pass",
                                     help="After a warm sweep, re-solve each step length from a neighbour "
                                          f"whose objective is lower by more than {IMPROVE_TRIGGER:.0%} (or "
                                          "where it has no gait) and keep the answer if it is better by more "
                                          f"than {IMPROVE_MARGIN:.0%}."),
    sweep_start: float = typer.Option(0.3, "--sweep-start", help="TL (m) a sweep starts from (cold)."),
) -> None:
    """Solve periodic gaits of the pelvis-mass compass walker for given step lengths."""
    try:
        tls = parse_tl(tl)
    except ValueError as exc:
        raise InputError(f"cannot read {tl!r}: {exc}", field="--tl") from None
    if not tls or any(t <= 0 for t in tls):
        raise InputError("step lengths must be > 0 m", field="--tl")
    if biped == DEFAULT_BIPED and not biped.exists() and (CHECKOUT / DEFAULT_BIPED).exists():
        biped = CHECKOUT / DEFAULT_BIPED
    cfg = load_biped(biped)
    ps_file, default = resolve_ps_path(ps)
    if default:
        info(f"no --ps given: using the bundled sample PS {ps_file}")
    path = load_ps(ps_file)
    fixed = None
    if step_time is not None:
        if step_time.strip().lower() == "cycle":
            fixed = path.cycle_duration
            if not fixed > 0:
                raise InputError("the PS artifact has no cycle_duration", file=ps_file, field="cycle_duration")
        else:
            try:
                fixed = float(step_time)
            except ValueError:
                raise InputError(f"expected seconds or 'cycle', got {step_time!r}", field="--step-time") from None
            if not fixed > 0:
                raise InputError("must be > 0 s", field="--step-time")
    if objective not in OBJECTIVES:
        raise InputError(f"expected one of {', '.join(OBJECTIVES)}", field="--objective")
    if impact is not None and impact not in ("locked_rail", "free_rail"):
        raise InputError("expected locked_rail or free_rail", field="--impact")
    if controls not in CONTROLS:
        raise InputError(f"expected one of {', '.join(CONTROLS)}", field="--controls")
    if not defect_tol >= 0:
        raise InputError("must be >= 0 (rad, rad/s, m, m/s)", field="--defect-tol")
    refinement = MeshRefinement(tol=defect_tol, max_intervals=max(max_intervals, intervals))
    problem = GaitProblem(cfg, path, objective=objective, ps_tolerance=ps_tolerance, step_time=fixed,
                          valid_strikes=not paper_constraints, single_swing=not multi_swing, impact=impact)
    with progress_bar("solving gaits", len(tls)) as advance:
        run = run_solve_gait(problem, tls, n_intervals=intervals, warm=not cold, start=sweep_start,
                             progress=advance, ps_path=str(ps_file), refinement=refinement,
                             controls=controls, improve=second_pass)
    write_artifact(output, "solve-gait", run.datasets(), attrs=run.artifact_attrs(),
                   group_attrs=run.group_attrs(), config=cfg, inputs=[ps_file, biped])
    _print_summary(run)
    attrs = run.artifact_attrs()
    n_ok, n_feas = attrs["n_strikes_valid"], attrs["n_feasible"]
    n_swing, n_valid = attrs["n_swing_valid"], attrs["n_valid"]
    info(f"{n_feas}/{len(tls)} step lengths feasible, {n_ok} of them with physically valid strikes, "
         f"{n_swing} with a single forward swing, {n_valid} with both; wrote {output}")
    if refinement.enabled:
        feas = [s for s in run.solutions if s.feasible]
        above = sum(s.local_defect > defect_tol for s in feas)
        refined = sum(s.refinement_rounds > 0 for s in feas)
        if feas:
            info(f"mesh refinement to local_defect <= {defect_tol:g}: {refined} gaits refined, final N "
                 f"{min(s.n_intervals for s in feas)}..{max(s.n_intervals for s in feas)}, max local_defect "
                 f"{max(s.local_defect for s in feas):.1e}" + (f"; {above} still above" if above else ""))
    if run.second_pass and len(tls) > 1:
        info(f"second pass ({run.improve_time_s:.1f} s): {len(run.improved)} step lengths improved from a "
             "neighbour" + (f" (TL {', '.join(f'{t:g}' for t in run.improved)} m)" if run.improved else ""))
    valid = [s for s in run.solutions if s.physically_valid]
    if valid:
        tfs = [s.t_f for s in valid]
        info(f"physically valid gaits for TL {min(s.TL for s in valid):g}..{max(s.TL for s in valid):g} m, "
             f"t_f {min(tfs):.3g}..{max(tfs):.3g} s")
    if paper_constraints and n_ok < n_feas:
        warn(f"{n_feas - n_ok} feasible gaits of eq. (5) as printed have strikes no real walker makes")
    if multi_swing and n_swing < n_feas:
        warn(f"{n_feas - n_swing} feasible gaits swing the leg back and forth within a step")
    if len(tls) == 1 and not run.solutions[0].feasible:
        s = run.solutions[0]
        raise NoSolutionError(f"no feasible gait for TL = {s.TL:g} m: Ipopt status {s.solver_status}, "
                              f"max constraint violation {s.max_constraint_violation:.3g}", field="--tl")


def _print_summary(run) -> None:
    table = Table(title="solve-gait")
    for col in ("TL (m)", "feasible", "strike ok", "one swing", "t_f (s)", "|u1| max (N m)", "|u2| max (N)",
                "F_N min (N)", "defect", "N", "iter", "time (s)"):
        table.add_column(col, justify="right")
    for s in run.solutions:
        r = s.summary_row
        feas = "yes" if r["feasible"] else f"[red]no: {s.solver_status}[/red]"
        strike = "yes" if r["strikes_valid"] else ("[red]no[/red]" if r["feasible"] else "-")
        swing = "yes" if r["swing_valid"] else (f"[red]no: {s.swing.crossings} crossings[/red]" if r["feasible"]
                                                 else "-")
        table.add_row(f"{r['TL']:.3f}", feas, strike, swing,
                      f"{r['t_f']:.3f}", f"{r['peak_u1']:.2f}", f"{r['peak_u2']:.2f}", f"{r['min_FN']:.2f}",
                      f"{s.local_defect:.1e}", str(s.n_intervals), str(r["iterations"]), f"{r['solve_time_s']:.3f}")
    console.print(table)


def register(app: typer.Typer) -> None:
    """Add ``solve-gait`` to the app."""
    app.command("solve-gait", help="Periodic gaits of the pelvis-mass compass walker (paper eq. 5) by "
                                   "Hermite-Simpson collocation and Ipopt, for one step length or a sweep."
                )(solve_gait)
