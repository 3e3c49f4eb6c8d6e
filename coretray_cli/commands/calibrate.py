"""The `coretray calibrate` command: a camera file from board views, a board on the tray, or a run."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional, Tuple

import typer


def calibrate(
    camera: Path = typer.Option(..., "--camera", help="The camera YAML to start from: what is not "
                                                      "calibrated (pose, ball colour, detection) is kept."),
    output: Path = typer.Option(..., "-o", "--output", help="The calibrated camera YAML to write."),
    board: Optional[Path] = typer.Option(None, "--board", help="Board YAML (configs/calibration/; its "
                                                               "'board' section: checkerboard or ChArUco, "
                                                               "square size in m)."),
    views: Optional[List[Path]] = typer.Option(None, "--views", help="Images or videos of the board for "
                                                                     "the intrinsics and distortion (repeat)."),
    every: int = typer.Option(1, "--every", min=1, help="Use every N-th frame of a video (1)."),
    fit_k3: bool = typer.Option(False, "--fit-k3", help="Fit the radial term k3 too (default: k3 = 0; "
                                                        "only views reaching the image corners fix it)."),
    tray_board: Optional[Path] = typer.Option(None, "--tray-board", help="An image of a ChArUco board "
                                                                         "lying on the tray, for the pose."),
    board_pose: Optional[Tuple[float, float, float, float]] = typer.Option(
        None, "--board-pose", help="Where that board lies: X Y Z (m, its first square's outer corner in "
                                   "the tray frame) and YAW (deg, its x axis from the tray's), face up."),
    tilt_deg: Optional[float] = typer.Option(None, "--tilt-deg", help="Tray tilt phi when the board "
                                                                     "was filmed (deg; 0)."),
    run: Optional[Path] = typer.Option(None, "--run", help="A run's video for the pose from the ball's "
                                                           "path (run.yaml beside it names the rest)."),
    tray: Optional[Path] = typer.Option(None, "--tray", help="Tray YAML of the run (overrides run.yaml)."),
    hall: Optional[Path] = typer.Option(None, "--hall", help="Hall log of the run (overrides run.yaml)."),
    time_offset: Optional[float] = typer.Option(None, "--time-offset", help="Hall time of the run's first "
                                                                            "frame (s; overrides run.yaml)."),
    fit_time_offset: bool = typer.Option(False, "--fit-time-offset", help="Fit the run's time offset (s) "
                                                                          "with the pose."),
    theta_free: bool = typer.Option(False, "--theta-free", help="Leave the run's theta free per frame "
                                                                "instead of holding it to the tray's "
                                                                "equation of motion (a tray the model "
                                                                "does not describe)."),
) -> None:
    """Calibrate the camera: intrinsics and distortion from board views, then its pose from a board
    on the tray or from a run; writes a camera YAML that `track` and `synth` read."""
    from coretray_cli.commands.common import info, progress_bar, warn
    from coretray_cli.errors import InputError
    from coretray_cli.vision.calibrate_stage import run_calibrate

    if views and board is None:
        raise InputError("board views need --board (the board's YAML)", field="--views")
    if tray_board is not None and (board is None or board_pose is None):
        raise InputError("a board on the tray needs --board and --board-pose X Y Z YAW", field="--tray-board")
    if tray_board is not None and run is not None:
        raise InputError("give the pose's source once: --tray-board or --run", field="--run")
    if tray_board is None and (board_pose is not None or tilt_deg is not None):
        opt = "--board-pose" if board_pose is not None else "--tilt-deg"
        raise InputError("is for the pose from a board on the tray: give --tray-board too", field=opt)
    if run is None:
        for opt, given in (("--fit-time-offset", fit_time_offset), ("--theta-free", theta_free),
                           ("--tray", tray is not None),
                           ("--hall", hall is not None), ("--time-offset", time_offset is not None)):
            if given:
                raise InputError("is for the pose from a run: give --run too", field=opt)
    if not views and tray_board is None and run is None:
        raise InputError("nothing to calibrate: give --views, --tray-board or --run", field="--camera")
    with progress_bar("calibrating", None) as advance:
        report = run_calibrate(camera, output, board=board, views=list(views or []), every=every,
                               fit_k3=fit_k3, tray_board=tray_board, board_pose=board_pose,
                               tilt_deg=0.0 if tilt_deg is None else tilt_deg, run=run, tray=tray,
                               hall=hall, time_offset=time_offset,
                               fit_time_offset=fit_time_offset, theta_free=theta_free, progress=advance)
    for line in report:
        if line.startswith("warning: "):
            warn(line[len("warning: "):])
        else:
            info(line)
    info(f"wrote {output}")


def register(app: typer.Typer) -> None:
    """Add `coretray calibrate` to the app."""
    app.command("calibrate", help="Calibrate the camera: intrinsics and distortion from views of a "
                                  "checkerboard or ChArUco board, the pose from a board on the tray "
                                  "or from a run; writes a camera YAML.")(calibrate)
