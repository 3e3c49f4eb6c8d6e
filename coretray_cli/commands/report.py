"""The `coretray report` command: the paper's figures and a walker animation."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from coretray_cli.commands.common import info, progress_bar, warn


def report(
    outdir: Path = typer.Option(..., "-o", "--output", help="Folder for the figures (PNG, "
                                                         "120 dpi), the GIF and report.yaml."),
    designs: Optional[List[Path]] = typer.Option(
        None, "--designs", help="`simulate-tray` artifact (.h5) of one tray design; repeat for "
                                "each design run under the same tilt -> Fig. 3b (theta, phi in deg)."),
    compare: Optional[List[Path]] = typer.Option(
        None, "--compare", help="`simulate-tray` artifact (.h5) to compare with the `--track` "
                                "given in the same position; repeatable -> Figs. 3c, 3d "
                                "(theta in deg, RMS difference in deg)."),
    track: Optional[List[Path]] = typer.Option(
        None, "--track", help="`track` artifact (.h5) measured in the run the n-th `--compare` "
                              "simulates; repeatable."),
    ps: Optional[Path] = typer.Option(None, "--ps", help="`fit-ps` artifact (.h5) -> Fig. 4b "
                                                         "(PS in m against phase s)."),
    ps_source: Optional[Path] = typer.Option(
        None, "--ps-source", help="`track` or `simulate-tray` artifact the PS was fitted to -> "
                                  "Fig. 4a (ball x in m against t in s); default: the fit's "
                                  "recorded input, if it exists."),
    gait: Optional[Path] = typer.Option(
        None, "--gait", help="`solve-gait` artifact (.h5) -> TL sweep, Figs. 4c, 4d and the "
                             "walker GIF."),
    gait_compare: Optional[List[Path]] = typer.Option(
        None, "--gait-compare", help="Further `solve-gait` artifact (.h5) drawn beside --gait in the "
                                     "TL sweep (TL in m), e.g. the paper's variant solved with "
                                     "--pelvis level --step-time free; repeatable."),
    tl: float = typer.Option(0.3, "--tl", help="Step length TL (m) of the gait to show: the "
                                               "nearest feasible one is used."),
    steps: int = typer.Option(4, "--steps", min=1, max=50,
                              help="Number of steps (1) in the walker animation."),
    fps: float = typer.Option(25.0, "--fps", help="Animation frame rate (1/s), played in real time."),
    design: Optional[Path] = typer.Option(
        None, "--design", help="`design` artifact (design.h5) -> per row the ball on the walker against the "
                               "bench run (theta in deg), the tilt profile (deg) and the hip efforts "
                               "(N^2 m^2 s)."),
    sweep: Optional[Path] = typer.Option(
        None, "--sweep", help="A `coretray sweep` results folder (or its sweep.parquet) -> the "
                              "design map (t_f in s over the swept axes, per TL in m) and the "
                              "best designs per TL (sweep_best.csv)."),
    max_rms_deg: Optional[float] = typer.Option(
        None, "--max-rms-deg", help="Fail (exit 1) when a simulated-vs-measured RMS difference "
                                    "is not below this (deg)."),
) -> None:
    """Make every figure whose inputs are given; print the files written."""
    from coretray_cli.report.build import (ReportResult, build_report, check_rms, pair_compares,
                                           write_summary)

    compares = pair_compares(compare, track)
    if sweep is not None and not (designs or compares or ps or ps_source or gait or design):
        res = ReportResult()                # the sweep's figures alone
    else:
        with progress_bar("report", 4) as advance:
            res = build_report(outdir, designs=list(designs or []), compares=compares,
                               ps=ps, ps_source=ps_source, gait=gait,
                               gait_compare=list(gait_compare or []), tl=tl, n_steps=steps, fps=fps,
                               design=design, progress=advance)
    if sweep is not None:
        from coretray_cli.report.sweep_figures import make_sweep_report

        files, notes, best = make_sweep_report(sweep, outdir)
        res.files.extend(files)
        res.notes.extend(notes)
        for line in best:
            info(line)
    summary = write_summary(res, outdir)
    for note in res.notes:
        warn(note)
    for line in res.skipped:
        info(f"skipped {line}")
    for run, rms in res.rms_deg.items():
        info(f"RMS simulated vs measured theta, run {run}: {rms:.3f} deg")
    info(f"wrote {len(res.files)} file(s):")
    for path in res.files + [summary]:
        typer.echo(f"  {path}")          # plain, unwrapped: one path a line for scripts
    check_rms(res, max_rms_deg)


def register(app: typer.Typer) -> None:
    """Add `coretray report` to the app."""
    app.command("report", help="Figures of the paper (Figs. 3b-3d, 4a-4d, the TL sweep) and a "
                               "walker animation (GIF) from the stage artifacts; each figure "
                               "is made when its inputs are given.")(report)
