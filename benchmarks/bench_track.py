"""Tracking throughput against the plain decode loop on the same video.

    python benchmarks/bench_track.py [VIDEO.mp4 CAMERA.yaml]

Without arguments a 10 s, 640x480 synthetic video is made first (``coretray synth``'s
library on the hardware tray and the Kinect v1 camera). Reported: frames per second of
(a) ``cv2.VideoCapture.read`` alone and (b) the `track` detector
(:func:`coretray_cli.vision.track.detect_video`, which decodes too, in a thread of its
own), best of 5 interleaved runs each, and their ratio (target >= 0.7); and the CPU time
per frame of each, which other processes on the machine disturb less than the wall clock.
The tracker decodes ahead in one thread while it detects in another, so on an idle
machine with two cores its throughput is the decoder's unless detection costs more CPU
per frame than decoding.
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
from coretray_cli.vision.track import detect_video  # noqa: E402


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


def main(argv: list[str]) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        video, camera_path = (argv[0], argv[1]) if len(argv) >= 2 else make_video(Path(tmp))
        camera = PinholeCamera(load_camera(camera_path))
        runs = {"decode": [], "track": []}
        for _ in range(5):
            runs["decode"].append(_timed(lambda: decode_only(video)))
            runs["track"].append(_timed(lambda: detect_video(video, camera).n_frames))
        decode = max(r[0] for r in runs["decode"]), min(r[1] for r in runs["decode"])
        track = max(r[0] for r in runs["track"]), min(r[1] for r in runs["track"])
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        print(f"video: {video if argv else '10 s synthetic, 640x480'} "
              f"({os.cpu_count()} CPUs, load average {load:.1f})")
        print(f"{'loop':<28}{'frames/s':>10}{'CPU ms/frame':>14}")
        print(f"{'decode only (VideoCapture)':<28}{decode[0]:>10.0f}{decode[1]:>14.3f}")
        print(f"{'track detection':<28}{track[0]:>10.0f}{track[1]:>14.3f}")
        ratio = track[0] / decode[0]
        print(f"ratio {ratio:.2f} (target >= 0.70): {'ok' if ratio >= 0.7 else 'BELOW TARGET'}")
        return 0 if ratio >= 0.7 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
