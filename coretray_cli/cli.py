"""The ``coretray`` command line (Typer).

Each command lives in a module of :mod:`coretray_cli.commands` (its option
declarations and a ``register(app)``), listed in :data:`COMMANDS`. A command's
module, and with it its stage's libraries (numpy, scipy, casadi, OpenCV,
matplotlib), is imported only when that command runs or shows its help, so
``coretray --help``, ``coretray STAGE --help`` and a mistyped option answer at
once. This module turns a :class:`~coretray_cli.errors.CoretrayError` into one
line on stderr and a nonzero exit, never a traceback.
"""

from __future__ import annotations

import importlib
import os
import sys
from difflib import get_close_matches
from typing import Any

# FFmpeg inside OpenCV prints its own diagnostics (e.g. "moov atom not found") on a
# damaged video; coretray reports the problem itself, in one line.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")

import typer  # noqa: E402
import typer.main  # noqa: E402
from typer.core import TyperCommand, TyperGroup  # noqa: E402

from coretray_cli import __version__  # noqa: E402
from coretray_cli.errors import CoretrayError  # noqa: E402

#: click's UsageError, as typer (which may bundle its own click) raises it.
_USAGE_ERROR = typer.BadParameter.__mro__[1]

#: command -> (module that defines it, its line in ``coretray --help``), in pipeline order.
#: A new command is one more line here and a module with ``register(app)``.
COMMANDS: dict[str, tuple[str, str]] = {
    "track": ("coretray_cli.commands.track",
              "Track the ball in a video of the tray: theta(t) (rad) with the hall-sensor tilt."),
    "synth": ("coretray_cli.commands.synth",
              "Make a synthetic experiment: video, hall log and truth of a simulated run."),
    "calibrate": ("coretray_cli.commands.calibrate",
                  "Calibrate the camera: intrinsics from board views, the pose from a board on "
                  "the tray or from a run."),
    "fit-damping": ("coretray_cli.commands.fit_damping",
                    "Identify the rolling resistance c (N m s/rad) from a release at constant "
                    "tilt."),
    "simulate-tray": ("coretray_cli.commands.simulate_tray",
                      "Simulate the ball in the tilting tray under a recorded tilt: theta(t), "
                      "tilt torque, events."),
    "fit-ps": ("coretray_cli.commands.fit_ps",
               "Fit the pelvis path PS (m) to one round trip of the ball's sagittal x."),
    "solve-gait": ("coretray_cli.commands.solve_gait",
                   "Periodic gaits of the pelvis-mass compass walker (paper eq. 5) for step "
                   "lengths TL (m)."),
    "passive-gait": ("coretray_cli.commands.passive_gait",
                     "Passive limit cycles of the compass walker on a slope and their Floquet "
                     "multipliers."),
    "design": ("coretray_cli.commands.design",
               "Design the tray (R, alpha(theta), mount) and its tilt profile that make the walker walk."),
    "sweep": ("coretray_cli.commands.sweep",
              "Design-space sweep on Dask: each design through simulate-tray, fit-ps and "
              "solve-gait; a Parquet table."),
    "report": ("coretray_cli.commands.report",
               "The paper's figures (Figs. 3b-4d, the TL sweep) and a walker animation."),
    "export": ("coretray_cli.commands.export",
               "Export an artifact as CSV tables (pandas) or a .mat file (MATLAB)."),
}


def load_command(name: str) -> Any:
    """The click command ``name`` of :data:`COMMANDS`, its module imported now."""
    module = importlib.import_module(COMMANDS[name][0])
    holder = typer.Typer(rich_markup_mode=None)   # plain help, as the group's
    module.register(holder)
    command = typer.main.get_command(holder)
    command.name = name
    return command


class _LazyGroup(TyperGroup):
    """The command group: commands from :data:`COMMANDS`, imported on first use; the
    group's own help lists them by their summary without importing any."""

    _listing = False

    def list_commands(self, ctx: Any) -> list[str]:
        return list(COMMANDS)

    def get_command(self, ctx: Any, cmd_name: str) -> Any:
        if cmd_name not in COMMANDS:
            return None
        if self._listing:
            summary = COMMANDS[cmd_name][1]
            return TyperCommand(cmd_name, help=summary, short_help=summary)
        command = self.commands.get(cmd_name)
        if command is None:
            command = self.commands[cmd_name] = load_command(cmd_name)
        return command

    def get_help_option(self, ctx: Any) -> Any:
        option = super().get_help_option(ctx)
        if option is not None and not isinstance(option.default, bool):
            # a bool default: typer then takes the unset flag as it is instead of building
            # its pydantic coercion (0.15 s of imports before every subcommand)
            option.default = False
        return option

    def resolve_command(self, ctx: Any, args: list[str]) -> Any:
        try:
            return super().resolve_command(ctx, args)
        except _USAGE_ERROR as exc:   # suggest the nearest commands, loaded or not
            matches = get_close_matches(args[0], list(COMMANDS)) if args else []
            if matches and "Did you mean" not in exc.message:
                exc.message = (f"{exc.message.rstrip('.')}. Did you mean "
                               f"{', '.join(repr(m) for m in matches)}?")
            raise

    def format_help(self, ctx: Any, formatter: Any) -> None:
        self._listing = True
        try:
            super().format_help(ctx, formatter)
        finally:
            self._listing = False


app = typer.Typer(
    name="coretray",
    cls=_LazyGroup,
    rich_markup_mode=None,   # click's plain help: rich's help formatter imports 0.17 s of modules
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


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``coretray`` console script (``argv`` default: sys.argv[1:])."""
    try:
        app(args=argv, prog_name="coretray")
    except CoretrayError as exc:
        typer.echo(f"coretray: error: {exc.message}", err=True)
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:
        typer.echo("coretray: interrupted; no artifact was written", err=True)
        sys.exit(130)
