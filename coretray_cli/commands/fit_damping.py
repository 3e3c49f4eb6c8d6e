"""The `coretray fit-damping` command: the rolling resistance c from a release at constant tilt."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from coretray_cli import defaults
from coretray_cli.commands.common import info


def fit_damping(
    release: Path = typer.Argument(..., help="A `track` (or `simulate-tray`) artifact (.h5) of a "
                                             "release from rest at constant tilt; uses theta "
                                             "(rad) and phi (rad)."),
    tray: Path = typer.Option(..., "--tray", help="Tray config YAML (geometry, ball, alpha)."),
    output: Path = typer.Option(..., "-o", "--output", help="The `fit-damping` artifact (.h5)."),
    max_tilt_variation_deg: float = typer.Option(
        defaults.MAX_TILT_VARIATION_DEG, "--max-tilt-variation-deg",
        help="Largest spread of the logged tilt (deg) still taken as constant."),
    c_guess: Optional[float] = typer.Option(None, "--c-guess",
                                            help="First guess of c (N m s/rad); default: the "
                                                 "tray config's damping.c."),
) -> None:
    """Least-squares fit of c, the release angle and the release instant to theta(t)."""
    import math

    from coretray_cli.config.tray import load_tray
    from coretray_cli.identify.damping import run_fit_damping
    from coretray_cli.io.artifacts import write_artifact

    cfg = load_tray(tray)
    fit = run_fit_damping(release, cfg, c_guess=c_guess,
                          max_tilt_variation_deg=max_tilt_variation_deg)
    deg = math.degrees
    info(f"c = {fit.c:.5g} N m s/rad, 95 % CI [{fit.c_ci95[0]:.5g}, {fit.c_ci95[1]:.5g}] "
         f"(independent residuals), [{fit.c_ci95_ar1[0]:.5g}, {fit.c_ci95_ar1[1]:.5g}] allowing "
         f"for their frame-to-frame correlation {fit.residual_lag1:.2f}")
    info(f"released from theta0 = {deg(fit.theta0):.3f} deg at t0 = {fit.release_time:.4f} s; "
         f"tilt phi = {deg(fit.phi):.3f} deg")
    info(f"residual RMS = {deg(fit.residual_rms):.3f} deg over {fit.n_used} frames "
         f"(noise estimate {deg(fit.noise_estimate):.3f} deg), {fit.nfev} simulations")
    write_artifact(output, "fit-damping", fit, config=cfg, inputs=[release, tray])
    info(f"wrote {output}")


def register(app: typer.Typer) -> None:
    """Add `coretray fit-damping` to the app."""
    app.command("fit-damping", help="Identify the viscous rolling resistance c (N m s/rad) from a "
                                    "release of the ball at constant tilt.")(fit_damping)
