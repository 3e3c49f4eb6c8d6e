"""The `coretray synth` command: a synthetic experiment (video, hall log, truth, run.yaml)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Optional

import typer



def synth(
    tray: Optional[Path] = typer.Option(None, "--tray", help="Tray config YAML (geometry, ball, damping, hall)."),
    camera: Path = typer.Option(..., "--camera", help="Camera config YAML (intrinsics, pose)."),
    tilt: Optional[Path] = typer.Option(None, "--tilt", help="Synth profile YAML: tilt phi(t), ball start "
                                                             "(deg), release time (s), video settings "
                                                             "(configs/tilt/)."),
    output: Path = typer.Option(..., "-o", "--output", help="Folder to write video.mp4, hall.csv, "
                                                            "truth.h5, run.yaml, tray.yaml, camera.yaml."),
    duration: Optional[float] = typer.Option(None, "--duration", help="Video length (s; overrides the profile)."),
    noise: Optional[float] = typer.Option(None, "--noise", help="Sensor noise std (DN, 8-bit; overrides the profile)."),
    seed: Optional[int] = typer.Option(None, "--seed", help="Noise seed (overrides the profile)."),
    allow_stops: bool = typer.Option(False, "--allow-stops",
                                     help="Write the run even if the ball hits a tray end faster than "
                                          "0.05 rad/s (default: refuse)."),
    render_camera: Optional[Path] = typer.Option(None, "--render-camera",
                                                 help="Film with this camera YAML instead; --camera is "
                                                      "still the run's camera.yaml (a wrong file)."),
    board: Optional[Path] = typer.Option(None, "--board", help="Instead of a run: a calibration video of "
                                                               "a board (configs/calibration/)."),
) -> None:
    """Simulate theta(t) under a tilt profile and film it with the camera."""
    from coretray_cli.commands.common import info, progress_bar, warn
    from coretray_cli.config.camera import load_camera
    from coretray_cli.config.tilt_profile import load_tilt_profile
    from coretray_cli.config.tray import load_tray
    from coretray_cli.errors import InputError
    from coretray_cli.io.artifacts import write_artifact
    from coretray_cli.vision.synth import run_synth

    if board is not None:
        _board_video(board, camera, output, render_camera)
        return
    if tray is None or tilt is None:
        raise InputError("a run needs --tray and --tilt (or --board for a calibration video)", field="--tilt")
    tray_cfg, camera_cfg, profile = load_tray(tray), load_camera(camera), load_tilt_profile(tilt)
    film = load_camera(render_camera) if render_camera is not None else None
    changes = {k: v for k, v in (("duration", duration), ("noise", noise), ("seed", seed)) if v is not None}
    if changes:
        from coretray_cli.config.base import parse_config
        from coretray_cli.config.tilt_profile import TiltProfile

        data = profile.model_dump(mode="json")
        data["video"].update(changes)
        profile = parse_config(data, TiltProfile, source=f"{tilt} (with command-line overrides)")
    with progress_bar("rendering", profile.n_frames) as advance:
        result = run_synth(tray_cfg, camera_cfg, profile, output, profile_path=tilt, tray_path=tray,
                           camera_path=camera, allow_stops=allow_stops, render_camera=film,
                           progress=advance)
    for e in result.impacts:
        warn(f"ball hits the {e.end} stop at t = {e.time:.2f} s at {abs(e.theta_dot_before):.2f} rad/s")
    truth_path = output / "truth.h5"
    write_artifact(truth_path, "synth", result.truth,
                   attrs={"kind": profile.kind, "profile": profile.name, "fps": profile.video.fps,
                          "time_offset": profile.video.time_offset,
                          "release_time": profile.release_time},
                   config={"tray": tray_cfg, "camera": camera_cfg, "profile": profile,
                           **({"render_camera": film} if film is not None else {})},
                   inputs=[tray, camera, tilt] + ([render_camera] if render_camera else []))
    th = result.truth.theta
    info(f"{result.n_frames} frames, theta {th.min() * 57.29578:.1f}..{th.max() * 57.29578:.1f} deg; "
         f"video {os.path.getsize(result.video) / 1e6:.2f} MB")
    info(f"wrote {result.video}, {result.hall}, {truth_path}, {output / 'run.yaml'}")


def _board_video(board: Path, camera: Path, output: Path, render_camera: Optional[Path]) -> None:
    """`synth --board`: render a calibration video and write its truth."""
    from coretray_cli.commands.common import info, progress_bar
    from coretray_cli.config.board import load_board_video
    from coretray_cli.config.camera import load_camera
    from coretray_cli.io.artifacts import Dataset, write_artifact
    from coretray_cli.vision.synth import run_board_synth

    spec = load_board_video(board)
    cam_path = render_camera if render_camera is not None else camera
    cam_cfg = load_camera(cam_path)
    with progress_bar("rendering", spec.views * spec.hold) as advance:
        res = run_board_synth(spec, cam_cfg, output, camera_path=cam_path, progress=advance)
    truth = output / "truth.h5"
    write_artifact(truth, "synth", {"camera_from_board": Dataset(res.camera_from_board, "m",
                                                                 "pose of the board in the camera frame, "
                                                                 "4x4 per frame")},
                   attrs={"kind": "calibration", "board": spec.board.label, "fps": spec.video.fps},
                   config={"camera": cam_cfg, "board_video": spec}, inputs=[board, cam_path])
    info(f"{res.n_frames} frames of {spec.board.label}; wrote {res.video}, {res.camera}, "
         f"{output / 'board.yaml'}, {truth}" + (f", {spec.views} views in {output / 'views'}" if spec.images else ""))


def register(app: typer.Typer) -> None:
    """Add `coretray synth` to the app."""
    app.command("synth", help="Make a synthetic experiment: simulate the ball under a tilt profile "
                              "and render the camera's video, the hall log and the truth.")(synth)
