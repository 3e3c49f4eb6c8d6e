"""The `coretray simulate-tray` command: theta(t) of the ball under a recorded tilt."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Optional

import typer

from coretray_cli import defaults
from coretray_cli.commands.common import info


def simulate_tray(
    tray: Path = typer.Option(..., "--tray", help="Tray config YAML (configs/trays/*.yaml)."),
    tilt: Path = typer.Option(..., "--tilt",
                              help="Tilt log: CSV with columns t (s) and counts (hall counts) or "
                                   "phi (rad), or a `track` artifact (.h5; its time and phi)."),
    output: Path = typer.Option(..., "-o", "--output", help="The `simulate-tray` artifact (.h5)."),
    theta0_deg: Optional[float] = typer.Option(
        None, "--theta0-deg", help="Initial ball angle theta0 (deg). Default: the first found "
                                   "theta of a `track` log (the run then starts at that frame)."),
    thetadot0: float = typer.Option(0.0, "--thetadot0", help="Initial ball rate (rad/s)."),
    initial: Optional[Path] = typer.Option(
        None, "--initial", help="Start from a `track` artifact (.h5): at its first found frame, "
                                "with theta0 (rad) and thetadot0 (rad/s) fitted through the model "
                                "to its first second of frames. For comparing with a video that "
                                "starts with the ball already moving."),
    c: Optional[float] = typer.Option(None, "--c", help="Rolling resistance c (N m s/rad). "
                                                        "Default: the tray config's damping.c."),
    damping: Optional[Path] = typer.Option(None, "--damping",
                                           help="Take c (N m s/rad) from a `fit-damping` "
                                                "artifact (.h5) instead of --c."),
    t_start: Optional[float] = typer.Option(None, "--t-start",
                                            help="Start of the simulation (s, log time). "
                                                 "Default: the start of the log."),
    t_end: Optional[float] = typer.Option(None, "--t-end", help="End of the simulation (s, log "
                                                                "time). Default: end of the log."),
    rate: Optional[float] = typer.Option(None, "--rate",
                                         help="Output rate (Hz). Default: the log's own sample "
                                              "times."),
    tilt_cutoff_hz: float = typer.Option(defaults.TILT_CUTOFF_HZ, "--tilt-cutoff-hz",
                                         help="Cutoff of the tilt smoothing spline (Hz; gain "
                                              "1/(1+(f/fc)^6))."),
    rtol: Optional[float] = typer.Option(None, "--rtol", help="Integrator relative tolerance "
                                                              f"(1). Default {defaults.RTOL:g}."),
    atol: Optional[float] = typer.Option(None, "--atol", help="Integrator absolute tolerance "
                                                              f"(rad, rad/s). Default {defaults.ATOL:g}."),
    method: str = typer.Option("auto", "--method",
                               help="Integrator: auto (explicit Dormand-Prince 5(4) with "
                                    "events in the integrator, switching to the L-stable "
                                    "Rosenbrock 5(4) if that fails), erk, rosenbrock, or "
                                    "SUNDIALS CVODES bdf / adams."),
) -> None:
    """Simulate theta(t) (rad) of the ball under a recorded tilt phi(t) (rad)."""
    from coretray_cli.config.tray import load_tray
    from coretray_cli.io.artifacts import write_artifact
    from coretray_cli.tray.stage import run_simulate_tray
    from coretray_cli.tray.tilt import read_tilt_log

    cfg = load_tray(tray)
    log = read_tilt_log(tilt, cfg)
    run = run_simulate_tray(cfg, log, theta0=None if theta0_deg is None else math.radians(theta0_deg),
                            thetadot0=thetadot0, c=c, damping=damping, t_start=t_start,
                            t_end=t_end, rate=rate, cutoff_hz=tilt_cutoff_hz, rtol=rtol,
                            atol=atol, method=method, initial=initial)
    res = run.result
    inputs = [tray, tilt] + [p for p in (damping, initial) if p is not None]
    write_artifact(output, "simulate-tray", run, config={"tray": cfg}, inputs=inputs)
    kinds = [e.kind for e in res.events]
    info(f"simulated {res.time[-1] - res.time[0]:.3f} s ({res.time.size} samples) from "
         f"theta0 = {math.degrees(run.theta0):.3f} deg, thetadot0 = {run.thetadot0:.4f} rad/s "
         f"({run.theta0_source}) with c = {run.c:.6g} N m s/rad "
         f"({run.c_source}); theta in [{math.degrees(res.theta.min()):.2f}, "
         f"{math.degrees(res.theta.max()):.2f}] deg; {kinds.count('bounce')} bounces, "
         f"{kinds.count('rest')} rests at the tray ends")
    info(f"wrote {output}")


def register(app: typer.Typer) -> None:
    """Add `coretray simulate-tray` to the app."""
    app.command("simulate-tray",
                help="Simulate the ball in the tilting tray (docs/model.md) under a recorded "
                     "tilt: theta(t) (rad), the tilt torque (N m), the ball's world position "
                     "(m) and the tray-end events.")(simulate_tray)
