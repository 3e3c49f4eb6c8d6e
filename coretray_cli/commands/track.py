"""The `coretray track` command: theta(t) from a video of the tray and its hall log."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer



def track(
    video: Path = typer.Argument(..., help="The video (.mp4, any format OpenCV reads); its "
                                           "run.yaml beside it names the tray, camera and hall log."),
    output: Optional[Path] = typer.Option(None, "-o", "--output",
                                          help="The `track` artifact (.h5); default track.h5 beside the video."),
    tray: Optional[Path] = typer.Option(None, "--tray", help="Tray config YAML (overrides run.yaml)."),
    camera: Optional[Path] = typer.Option(None, "--camera", help="Camera config YAML (overrides run.yaml)."),
    hall: Optional[Path] = typer.Option(None, "--hall", help="Hall log CSV: t (s), counts or phi (rad) "
                                                            "(overrides run.yaml)."),
    time_offset: Optional[float] = typer.Option(None, "--time-offset",
                                                help="Hall-log time of the first frame (s; overrides run.yaml)."),
    centre: str = typer.Option("refined", "--centre",
                               help="Ball centre estimate: 'refined' (the outline from chroma gradients, "
                                    "its silhouette cone; default), 'contour' (the cone of the colour "
                                    "mask's contour, the tracker before it) or 'mec' (the mask's minimum "
                                    "enclosing circle, the paper's)."),
    debug_video: Optional[Path] = typer.Option(None, "--debug-video",
                                               help="Write the frames with the detection drawn (.mp4)."),
) -> None:
    """Detect the ball in every frame and recover theta (rad) on the tilted tray."""
    from coretray_cli.commands.common import info, progress_bar, warn
    from coretray_cli.config.camera import load_camera
    from coretray_cli.config.run import MANIFEST_NAME, load_run
    from coretray_cli.config.tray import load_tray
    from coretray_cli.errors import InputError
    from coretray_cli.io.artifacts import write_artifact
    from coretray_cli.vision.track import CENTRE_METHODS, run_track
    from coretray_cli.vision.video import probe_video

    if centre not in CENTRE_METHODS:
        raise InputError(f"must be one of {', '.join(CENTRE_METHODS)}", field="--centre")
    info_video = probe_video(video)
    manifest = video.parent / MANIFEST_NAME
    run = load_run(manifest) if manifest.is_file() else None
    if run is not None:
        named = run.file("video", must_exist=False)
        if named is not None and named.resolve() != video.resolve():
            warn(f"{manifest} names video {run.manifest.video!r}, not {video.name}; using its other files")

    def pick(given: Optional[Path], key: str) -> Path:
        if given is not None:
            return given
        if run is None:
            raise InputError(f"no {MANIFEST_NAME} beside the video; pass --{key}", file=video)
        return run.file(key)

    tray_path, camera_path, hall_path = pick(tray, "tray"), pick(camera, "camera"), pick(hall, "hall")
    if time_offset is None:
        if run is None:
            raise InputError(f"no {MANIFEST_NAME} beside the video; pass --time-offset", file=video)
        time_offset = run.manifest.time_offset
    tray_cfg, camera_cfg = load_tray(tray_path), load_camera(camera_path)
    out = output if output is not None else video.parent / "track.h5"
    with progress_bar("tracking", info_video.frame_count) as advance:
        result = run_track(video, camera_cfg, tray_cfg, hall_path, time_offset, centre=centre,
                           progress=advance, debug_video=debug_video, info=info_video)
    n = len(result.found)
    info(f"ball found in {result.found.sum()} of {n} frames ({100 * result.found_fraction:.1f} %)"
         f"; rejected: {result.rejected['no_ball']} without a ball, {result.rejected['hidden']} with "
         f"less than {100 * camera_cfg.detection.min_visible_fraction:.0f} % of its outline seen, "
         f"{result.rejected['size']} of implausible size, {result.rejected['off_path']} off the path")
    if result.found_fraction < 0.9:
        warn("fewer than 90 % of frames have a ball; check the HSV range and the response (tone "
             "curve) in the camera config (--debug-video shows the detection)")
    inputs = [video, hall_path, tray_path, camera_path] + ([manifest] if run is not None else [])
    write_artifact(out, "track", result,
                   attrs={"video": str(video), "kind": run.manifest.kind if run else "custom"},
                   config={"tray": tray_cfg, "camera": camera_cfg}, inputs=inputs)
    info(f"wrote {out}")
    if debug_video is not None:
        info(f"wrote {debug_video}")


def register(app: typer.Typer) -> None:
    """Add `coretray track` to the app."""
    app.command("track", help="Track the ball in a video of the tray: theta(t) (rad) from the "
                              "ball's outline (chroma gradients; --centre), the camera pose and "
                              "the hall-sensor tilt.")(track)
