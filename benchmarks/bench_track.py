"""Tracking throughput against the plain decode loop on the same video.

    python benchmarks/bench_track.py [VIDEO.mp4 CAMERA.yaml] [--runs N]

Without a video a 10 s, 640x480 synthetic video is made first (``coretray synth``'s
library on the hardware tray and the Kinect v1 camera). Reported: frames per second of
(a) ``cv2.VideoCapture.read`` alone and (b) the `track` detector
(:func:`coretray_cli.vision.search.detect_video`, which opens and decodes the video too,
in a thread of its own), best and median of N interleaved runs each (default 9), their
ratio (target >= 0.7); and the CPU time per frame of each. (c) the colour-blob tracker
(``--centre contour``, the tracker before the outline) is timed beside them. Other processes on the machine
disturb the wall clock much more than the CPU time: when they hold the cores, throughput
follows CPU time per frame, so the CPU ratio is printed as well, with the load average
before and after.

The tracker decodes with one FFmpeg thread in a thread of its own while it detects in
the main thread: on an idle machine with two cores its throughput is that of the
single-threaded decoder, on a loaded one that of its total CPU time per frame.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import cv2

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from coretray_cli.config.camera import load_camera  # noqa: E402
from coretray_cli.vision.camera import PinholeCamera  # noqa: E402
from coretray_cli.vision.search import detect_video  # noqa: E402


def _timed(fn) -> tuple[float, float]:
    """(frames per second of wall time, CPU ms per frame) of ``fn() -> n_frames``."""
    c0, t0 = time.process_time(), time.perf_counter()
    n = fn()
    return n / (time.perf_counter() - t0), 1e3 * (time.process_time() - c0) / n


def decode_only(path: str) -> int:
    cap = cv2.VideoCapture(path)
    n = 0
    while True:
        ok, _ = cap.read()
        if not ok:
            break
        n += 1
    cap.release()
    return n


def make_video(folder: Path) -> tuple[str, str]:
    from coretray_cli.config.tilt_profile import load_tilt_profile
    from coretray_cli.config.tray import load_tray
    from coretray_cli.vision.synth import run_synth

    camera_path = ROOT / "configs/camera/kinect_v1.yaml"
    profile = load_tilt_profile(ROOT / "configs/tilt/end_to_end.yaml")
    profile = profile.model_copy(update={"video": profile.video.model_copy(update={"duration": 10.0})})
    run_synth(load_tray(ROOT / "configs/trays/hardware.yaml"), load_camera(camera_path), profile,
              folder, camera_path=camera_path)
    return str(folder / "video.mp4"), str(camera_path)


def _summary(runs: list[tuple[float, float]]) -> tuple[float, float, float]:
    """(best fps, median fps, least CPU ms/frame) of a list of :func:`_timed` results."""
    fps = sorted(r[0] for r in runs)
    return fps[-1], fps[len(fps) // 2], min(r[1] for r in runs)


def main(argv: list[str]) -> int:
    n_runs = 9
    if "--runs" in argv:
        k = argv.index("--runs")
        n_runs = int(argv[k + 1])
        argv = argv[:k] + argv[k + 2:]
    with tempfile.TemporaryDirectory() as tmp:
        video, camera_path = (argv[0], argv[1]) if len(argv) >= 2 else make_video(Path(tmp))
        camera = PinholeCamera(load_camera(camera_path))
        load0 = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        runs = {"decode": [], "track": [], "blob": []}
        for _ in range(n_runs):
            runs["decode"].append(_timed(lambda: decode_only(video)))
            runs["track"].append(_timed(lambda: detect_video(video, camera).n_frames))
            runs["blob"].append(_timed(lambda: detect_video(video, camera, method="contour").n_frames))
        load1 = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        decode, track, blob = _summary(runs["decode"]), _summary(runs["track"]), _summary(runs["blob"])
        print(f"video: {video if argv else '10 s synthetic, 640x480'} ({os.cpu_count()} CPUs, "
              f"load average {load0:.1f} before, {load1:.1f} after; {n_runs} runs each)")
        print(f"{'loop':<28}{'best fps':>10}{'median fps':>12}{'CPU ms/frame':>14}")
        print(f"{'decode only (VideoCapture)':<28}{decode[0]:>10.0f}{decode[1]:>12.0f}{decode[2]:>14.3f}")
        print(f"{'track detection (outline)':<28}{track[0]:>10.0f}{track[1]:>12.0f}{track[2]:>14.3f}")
        print(f"{'colour blob (contour)':<28}{blob[0]:>10.0f}{blob[1]:>12.0f}{blob[2]:>14.3f}")
        ratio = track[0] / decode[0]
        print(f"ratio {ratio:.2f} of best fps (median {track[1] / decode[1]:.2f}, CPU time "
              f"{decode[2] / track[2]:.2f}); target >= 0.70: {'ok' if ratio >= 0.7 else 'BELOW TARGET'}")
        return 0 if ratio >= 0.7 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
