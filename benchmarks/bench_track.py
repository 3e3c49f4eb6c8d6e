"""Tracking throughput against the plain decode loop on the same video.

    python benchmarks/bench_track.py [VIDEO.mp4 CAMERA.yaml]

Without arguments a 10 s, 640x480 synthetic video is made first (``coretray synth``'s
library on the hardware tray and the Kinect v1 camera). Reported: frames per second of
(a) ``cv2.VideoCapture.read`` alone and (b) the `track` detector
(:func:`coretray_cli.vision.track.detect_video`, which decodes too), best of 3 runs each,
and their ratio (target >= 0.7).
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


def decode_only(path: str) -> float:
    cap = cv2.VideoCapture(path)
    n, t0 = 0, time.perf_counter()
    while True:
        ok, _ = cap.read()
        if not ok:
            break
        n += 1
    dt = time.perf_counter() - t0
    cap.release()
    return n / dt


def tracking(path: str, camera: PinholeCamera) -> float:
    t0 = time.perf_counter()
    det = detect_video(path, camera)
    return det.n_frames / (time.perf_counter() - t0)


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
        decode = max(decode_only(video) for _ in range(3))
        track = max(tracking(video, camera) for _ in range(3))
        print(f"video: {video if argv else '10 s synthetic, 640x480'} ({os.cpu_count()} CPUs)")
        print(f"{'loop':<28}{'frames/s':>10}")
        print(f"{'decode only (VideoCapture)':<28}{decode:>10.0f}")
        print(f"{'track detection':<28}{track:>10.0f}")
        ratio = track / decode
        print(f"ratio {ratio:.2f} (target >= 0.70): {'ok' if ratio >= 0.7 else 'BELOW TARGET'}")
        return 0 if ratio >= 0.7 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
