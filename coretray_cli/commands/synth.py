"""The `coretray synth` command: a synthetic experiment (video, hall log, truth, run.yaml)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Optional

import typer

from coretray_cli.commands.common import info, progress_bar, warn
from coretray_cli.io.artifacts import write_artifact


def synth(
    tray: Path = typer.Option(..., "--tray", help="Tray config YAML (geometry, ball, damping, hall)."),
    camera: Path = typer.Option(..., "--camera", help="Camera config YAML (intrinsics, pose)."),
    tilt: Path = typer.Option(..., "--tilt", help="Synth profile YAML: tilt phi(t), ball start (deg), "
                                                  "release time (s), video settings (configs/tilt/)."),
    output: Path = typer.Option(..., "-o", "--output", help="Folder to write video.mp4, hall.csv, "
                                                            "truth.h5, run.yaml, tray.yaml, camera.yaml."),
    duration: Optional[float] = typer.Option(None, "--duration", help="Video length (s; overrides the profile)."),
    noise: Optional[float] = typer.Option(None, "--noise", help="Sensor noise std (DN, 8-bit; overrides the profile)."),
    seed: Optional[int] = typer.Option(None, "--seed", help="Noise seed (overrides the profile)."),
    allow_stops: bool = typer.Option(False, "--allow-stops",
                                     help="Write the run even if the ball hits a tray end faster than "
                                          "0.05 rad/s (default: refuse)."),
) -> None:
    """Simulate theta(t) under a tilt profile and film it with the camera."""
    from coretray_cli.config.camera import load_camera
    from coretray_cli.config.tilt_profile import load_tilt_profile
    from coretray_cli.config.tray import load_tray
    from coretray_cli.vision.synth import run_synth

    tray_cfg, camera_cfg, profile = load_tray(tray), load_camera(camera), load_tilt_profile(tilt)
    changes = {k: v for k, v in (("duration", duration), ("noise", noise), ("seed", seed)) if v is not None}
    if changes:
        from coretray_cli.config.base import parse_config
        from coretray_cli.config.tilt_profile import TiltProfile

        data = profile.model_dump(mode="json")
        data["video"].update(changes)
        profile = parse_config(data, TiltProfile, source=f"{tilt} (with command-line overrides)")
    with progress_bar("rendering", profile.n_frames) as advance:
        result = run_synth(tray_cfg, camera_cfg, profile, output, profile_path=tilt, tray_path=tray,
                           camera_path=camera, allow_stops=allow_stops, progress=advance)
    for e in result.impacts:
        warn(f"ball hits the {e.end} stop at t = {e.time:.2f} s at {abs(e.theta_dot_before):.2f} rad/s")
    truth_path = output / "truth.h5"
    write_artifact(truth_path, "synth", result.truth.to_datasets(),
                   attrs={"kind": profile.kind, "profile": profile.name, "fps": profile.video.fps,
                          "time_offset": profile.video.time_offset,
                          "release_time": profile.release_time, "stop_events": len(result.truth.stop_events)},
                   config={"tray": tray_cfg, "camera": camera_cfg, "profile": profile},
                   inputs=[tray, camera, tilt])
    th = result.truth.theta
    info(f"{result.n_frames} frames, theta {th.min() * 57.29578:.1f}..{th.max() * 57.29578:.1f} deg; "
         f"video {os.path.getsize(result.video) / 1e6:.2f} MB")
    info(f"wrote {result.video}, {result.hall}, {truth_path}, {output / 'run.yaml'}")


def register(app: typer.Typer) -> None:
    """Add `coretray synth` to the app."""
    app.command("synth", help="Make a synthetic experiment: simulate the ball under a tilt profile "
                              "and render the camera's video, the hall log and the truth.")(synth)
