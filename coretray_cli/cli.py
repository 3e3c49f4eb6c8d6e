"""The ``coretray`` command line (Typer).

Each stage lives in :mod:`coretray_cli.commands`; this module only assembles
the app and turns :class:`~coretray_cli.errors.CoretrayError` into one line on
stderr and a nonzero exit, never a traceback.
"""

from __future__ import annotations

import os
import sys

# FFmpeg inside OpenCV prints its own diagnostics (e.g. "moov atom not found") on a
# damaged video; coretray reports the problem itself, in one line.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")

import typer  # noqa: E402

from coretray_cli import __version__  # noqa: E402
from coretray_cli.commands import (export, fit_damping, fit_ps, passive_gait, report, simulate_tray,
                                   solve_gait, sweep, synth, track)
from coretray_cli.errors import CoretrayError  # noqa: E402

app = typer.Typer(
    name="coretray",
    help="Core-located actuation for walking robots: track a ball in a tilting tray, "
         "identify and simulate it, fit the pelvis path PS and solve compass-walker gaits. "
         "SI units throughout (m, kg, s, rad); degrees only where an option says _deg.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"coretray {__version__}")
        raise typer.Exit()


@app.callback()
def _root(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="Print the version and exit.")) -> None:
    """coretray: ball-tray core actuation, from video to walking gaits."""


for _module in (track, synth, fit_damping, simulate_tray, fit_ps, solve_gait, passive_gait, sweep, report,
                export):
    _module.register(app)


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``coretray`` console script."""
    try:
        app(args=argv, prog_name="coretray")
    except CoretrayError as exc:
        typer.echo(f"coretray: error: {exc.message}", err=True)
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:
        typer.echo("coretray: interrupted; no artifact was written", err=True)
        sys.exit(130)
