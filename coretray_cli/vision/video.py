"""Decoding a video: opening it, what it reports, and its frames decoded ahead in a thread."""

from __future__ import annotations

import queue
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from coretray_cli.errors import InputError

#: FFmpeg threads of the tracker's decoder. One: frame-threaded decoding of the 640x480
#: mp4v videos costs more CPU per frame than a single thread (measured 0.39..0.45 against
#: 0.36 ms, the more the idler the machine), and the tracker needs the other core for the
#: detection running beside the decode thread; on a loaded machine throughput follows
#: the total CPU time per frame.
DECODE_THREADS = 1


@dataclass
class VideoInfo:
    """What OpenCV reports about a video before decoding it: frame rate fps (Hz), frame
    count and size (px)."""

    fps: float
    frame_count: int
    width: int
    height: int


def open_video(path: str | Path, decode_threads: int = 0) -> tuple[cv2.VideoCapture, VideoInfo]:
    """Open the video at ``path`` for decoding and read its frame rate, length and size.

    decode_threads : FFmpeg decoder threads (0: OpenCV's default, one per core).
    Unreadable, missing or empty -> InputError.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("video file not found", file=path)
    params = [cv2.CAP_PROP_N_THREADS, decode_threads] if decode_threads > 0 else []
    cap = cv2.VideoCapture(str(path), cv2.CAP_ANY, params)
    try:
        if not cap.isOpened():
            raise InputError("cannot open the video (not a video OpenCV can decode?)", file=path)
        info = VideoInfo(float(cap.get(cv2.CAP_PROP_FPS)), int(cap.get(cv2.CAP_PROP_FRAME_COUNT)),
                         int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
        if info.frame_count <= 0 or info.width <= 0:
            raise InputError("the video has no frames", file=path)
    except BaseException:
        cap.release()
        raise
    return cap, info


def probe_video(path: str | Path) -> VideoInfo:
    """Open the video at ``path`` and read its frame rate, length and size; unreadable ->
    InputError."""
    cap, info = open_video(path)
    cap.release()
    return info


def read_frames(source: str | Path | cv2.VideoCapture, prefetch: int = 2, chunk: int = 2,
                decode_threads: int = DECODE_THREADS) -> Iterator[np.ndarray]:
    """Decoded BGR frames of a video ``source`` (a path, or a capture from :func:`open_video`,
    which is released at the end), decoded ahead in a background thread; decode_threads :
    FFmpeg decoder threads when ``source`` is a path.

    OpenCV releases the GIL while decoding, so decoding overlaps the detection of the
    previous frames; frames are handed over ``chunk`` at a time (at most ``prefetch``
    chunks ahead) to keep the hand-over cheap and the frames still in cache when detected.
    """
    cap = source if isinstance(source, cv2.VideoCapture) else open_video(source, decode_threads)[0]
    # Two C-level queues (no Python-level locks and conditions per hand-over): chunks go one
    # way, credits back; the decoder takes a credit before each chunk, so it runs at most
    # ``prefetch`` chunks ahead and a consumer that stops early stops it with a False credit.
    chunks: queue.SimpleQueue = queue.SimpleQueue()
    credit: queue.SimpleQueue = queue.SimpleQueue()
    for _ in range(prefetch):
        credit.put(True)

    def decode() -> None:
        try:
            while credit.get():
                frames = []
                while len(frames) < chunk:
                    ok, frame = cap.read()
                    if not ok:
                        break
                    frames.append(frame)
                if not frames:
                    break
                chunks.put(frames)
        finally:
            chunks.put(None)

    worker = threading.Thread(target=decode, name="coretray-decode", daemon=True)
    worker.start()
    try:
        while (frames := chunks.get()) is not None:
            credit.put(True)
            yield from frames
    finally:
        credit.put(False)
        worker.join()
        cap.release()
