"""The `coretray fit-ps` command: the pelvis path PS from one round trip of the ball."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from coretray_cli import defaults
from coretray_cli.commands.common import info


def fit_ps(
    artifact: Path = typer.Argument(..., help="A `track` or `simulate-tray` artifact (.h5); "
                                              "uses the ball's world x (m)."),
    output: Path = typer.Option(..., "-o", "--output", help="The `fit-ps` artifact to write (.h5)."),
    cycle: Optional[int] = typer.Option(None, "--cycle",
                                        help="Index (0-based) of the round trip to fit; "
                                             "default: the first complete one."),
    form: str = typer.Option("periodic", "--form",
                             help="periodic: PS(0) = PS(1) and PS'(0) = PS'(1) imposed "
                                  "(needed for a periodic gait); unconstrained: plain least "
                                  "squares as in the paper."),
    start: str = typer.Option("first", "--start",
                              help="End a round trip starts at: first (whichever comes first), "
                                   "front (largest x) or rear (smallest x)."),
    hysteresis: float = typer.Option(defaults.PS_HYSTERESIS, "--hysteresis",
                                     help="Turning-point hysteresis as a fraction (1) of the "
                                          "range of x; larger ignores bigger wiggles."),
    end_tolerance: float = typer.Option(defaults.PS_END_TOLERANCE, "--end-tolerance",
                                        help="A turning point within this fraction (1) of the "
                                             "range of x from an end counts as reaching it."),
) -> None:
    """Split x(t) into round trips and fit PS(s), a 5th-order polynomial in s in [0, 1]."""
    from coretray_cli.identify.ps import run_fit_ps
    from coretray_cli.io.artifacts import write_artifact

    res = run_fit_ps(artifact, cycle=cycle, form=form, start=start, hysteresis=hysteresis,
                        end_tolerance=end_tolerance)
    info(f"{len(res.round_trips)} round trip(s) in {artifact}:")
    for rt in res.round_trips:
        mark = "  <- fitted" if rt.index == res.cycle_index else ""
        info(f"  [{rt.index}] {rt.start_time:9.3f} s to {rt.end_time:9.3f} s "
             f"({rt.duration:.3f} s, from the {rt.start_end} end){mark}")
    fit = res.fit
    coeffs = ", ".join(f"{a:.6g}" for a in fit.coefficients)
    info(f"PS ({fit.form}) over {res.s.size} samples: a = [{coeffs}] m")
    info(f"R^2 = {fit.r_squared:.5f}, RMS residual = {1e3 * fit.rms_residual:.2f} mm, "
         f"cycle duration = {res.cycle_duration:.3f} s")
    write_artifact(output, "fit-ps", res, inputs=[artifact])
    info(f"wrote {output}")


def register(app: typer.Typer) -> None:
    """Add `coretray fit-ps` to the app."""
    app.command("fit-ps", help="Fit the pelvis path PS (5th-order polynomial in phase s) to one "
                               "round trip of the ball's sagittal coordinate x (m).")(fit_ps)
