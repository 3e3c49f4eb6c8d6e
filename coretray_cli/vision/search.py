"""Following the ball from frame to frame: where to look, and the detections of a video.

After a detection the next frame is searched around the position predicted at constant
velocity from the last two detections. The pixels searched are most of a frame's
detection cost, so the search widens only as needed: a tight window, then the configured
window, then the whole frame (:class:`BlobSearch`). :func:`detect_video` runs that search
over every frame of a video while another thread decodes it
(:func:`coretray_cli.vision.video.read_frames`), and fits the silhouette cones of the
blobs found in batches (:mod:`coretray_cli.vision.cone`).
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

import cv2
import numpy as np

from coretray_cli.errors import InputError
from coretray_cli.vision.camera import PinholeCamera
from coretray_cli.vision.cone import fit_cones
from coretray_cli.vision.detect import BallDetector, Blob
from coretray_cli.vision.video import DECODE_THREADS, VideoInfo, open_video, read_frames

#: Frames whose silhouette cones are fitted together (vectorised) while the video is read:
#: enough to amortise the per-call cost of the fit, few enough to keep the contours of the
#: waiting frames small in memory (~256 x 200 points).
FIT_BATCH = 256
#: Margin of every search window beyond the ball's last radius (px): the radius of a ball
#: rolling towards the camera grows by about a pixel between frames, and the opening
#: kernel rounds the blob's edge by one more.
WINDOW_MARGIN_PX = 4.0
#: The tight window reaches this fraction of the last frame-to-frame motion past the
#: prediction, per image axis (1): the motion changes by far less than half between frames
#: unless the ball bounces.
TIGHT_MOTION_FRACTION = 0.5
#: A blob in the tight window smaller than this fraction of the last radius (1) is a
#: fragment (the ball half outside the window, or half hidden), not the ball.
FRAGMENT_RATIO = 0.8
#: The configured window (``roi_scale`` radii) reaches this multiple of the last motion
#: past the prediction, per axis (1): a bounce off an end stop reverses the motion.
WIDE_MOTION_FACTOR = 1.5
#: Smallest usable window side (px); a narrower window (at the image edge) is skipped.
MIN_WINDOW_PX = 4


def search_window(u: float, v: float, rx: float, ry: float, w: int, h: int):
    """Search window (x0, y0, x1, y1) px of half-sizes (rx, ry) px around (u, v) px,
    clipped to the w x h frame; None if less than MIN_WINDOW_PX wide."""
    x0, y0 = int(max(u - rx, 0)), int(max(v - ry, 0))
    x1, y1 = int(min(u + rx + 1, w)), int(min(v + ry + 1, h))
    return (x0, y0, x1, y1) if x1 - x0 > MIN_WINDOW_PX and y1 - y0 > MIN_WINDOW_PX else None


@dataclass
class TrackState:
    """The last detection: blob centre (u, v) px, radius r px, and its motion (du, dv) px
    since the detection before it."""

    u: float
    v: float
    r: float
    du: float = 0.0
    dv: float = 0.0

    def predicted(self) -> tuple[float, float]:
        """Centre (px) in the next frame at constant velocity."""
        return self.u + self.du, self.v + self.dv


def next_blob(detector: BallDetector, frame: np.ndarray, track: TrackState | None, scale: float,
              w: int, h: int) -> Blob | None:
    """The ball's blob in ``frame`` after the detection ``track`` (None: the ball was lost).

    Searched at the position predicted at constant velocity, widening only as needed:
    (1) a tight window, the last radius plus WINDOW_MARGIN_PX plus TIGHT_MOTION_FRACTION of
    the last motion along each image axis, accepted if the blob lies inside it and is at
    least FRAGMENT_RATIO of the last radius; (2) the configured window, ``scale`` radii
    plus WINDOW_MARGIN_PX plus WIDE_MOTION_FACTOR times the last motion along each axis;
    (3) the whole frame. A blob cut by a window's edge moves on to the next step.
    """
    if track is not None:
        u, v = track.predicted()
        r, adu, adv = track.r, abs(track.du), abs(track.dv)
        win = search_window(u, v, r + WINDOW_MARGIN_PX + TIGHT_MOTION_FRACTION * adu,
                            r + WINDOW_MARGIN_PX + TIGHT_MOTION_FRACTION * adv, w, h)
        if win is not None:
            blob = detector.find(frame, win)
            if blob is not None and not blob.touches_window and blob.mec_radius >= FRAGMENT_RATIO * r:
                return blob
        rs = scale * r + WINDOW_MARGIN_PX
        win = search_window(u, v, rs + WIDE_MOTION_FACTOR * adu, rs + WIDE_MOTION_FACTOR * adv, w, h)
        if win is not None:
            blob = detector.find(frame, win)
            if blob is not None and not blob.touches_window:
                return blob
    return detector.find(frame)


def advance_track(track: TrackState | None, blob: Blob | None) -> TrackState | None:
    """The track after a frame's detection ``blob`` (None: the ball is lost)."""
    if blob is None:
        return None
    u, v = float(blob.mec_centre[0]), float(blob.mec_centre[1])
    du, dv = (u - track.u, v - track.v) if track is not None else (0.0, 0.0)
    return TrackState(u, v, blob.mec_radius, du, dv)


@dataclass
class FrameDetections:
    """Per-frame detections of a video (N frames); NaN where no blob was found.

    pixel_mec, radius_mec : minimum enclosing circle centre (N,2) and radius (N,), px.
    pixel_refined : image of the fitted cone axis, i.e. of the ball's centre (N,2), px.
    axis_refined : that axis as a unit ray in the camera frame (N,3).
    half_angle : the fitted cone's half-angle beta (N,), rad.
    fps : frame rate (Hz); width, height : frame size (px).
    """

    pixel_mec: np.ndarray
    radius_mec: np.ndarray
    pixel_refined: np.ndarray
    axis_refined: np.ndarray
    half_angle: np.ndarray
    fps: float
    width: int
    height: int

    @property
    def n_frames(self) -> int:
        """Number of frames N."""
        return len(self.radius_mec)


class ConeBatches:
    """Each frame's blob, its cone fitted FIT_BATCH frames at a time (bounded memory).

    :meth:`add` takes a frame's blob (or None); :meth:`detections` fits what is left and
    returns the :class:`FrameDetections` of all frames added.
    """

    def __init__(self, camera: PinholeCamera, batch: int = FIT_BATCH):
        self.camera = camera
        self.batch = batch
        self._blobs: list[Blob | None] = []
        self._parts: list[tuple[np.ndarray, ...]] = []

    def __len__(self) -> int:
        return sum(len(p[1]) for p in self._parts) + len(self._blobs)

    def add(self, blob: Blob | None) -> None:
        """Append the next frame's blob (None: no ball in that frame)."""
        self._blobs.append(blob)
        if len(self._blobs) >= self.batch:
            self._fit()

    def _fit(self) -> None:
        """Cone fits of the waiting frames' blobs, in one vectorised call."""
        blobs, n = self._blobs, len(self._blobs)
        mec, radius = np.full((n, 2), np.nan), np.full(n, np.nan)
        axis, beta = np.full((n, 3), np.nan), np.full(n, np.nan)
        index = [k for k, b in enumerate(blobs) if b is not None]
        cam = self.camera
        cones = fit_cones(cam, [blobs[k].contour for k in index], (cam.width, cam.height))
        for k, cone in zip(index, cones):
            if cone is not None:
                mec[k], radius[k], axis[k], beta[k] = (blobs[k].mec_centre, blobs[k].mec_radius,
                                                       cone.axis, cone.half_angle)
        self._parts.append((mec, radius, axis, beta))
        self._blobs = []

    def detections(self, fps: float) -> FrameDetections:
        """All frames' detections (fps: the video's frame rate, Hz)."""
        self._fit()
        mec, radius, axis, beta = (np.concatenate(a) for a in zip(*self._parts))
        cam = self.camera
        pixel_refined = cam.project(cam.t + axis @ cam.R.T)
        return FrameDetections(mec, radius, pixel_refined, axis, beta, fps, cam.width, cam.height)


@contextlib.contextmanager
def _opencv_threads(n: int) -> Iterator[None]:
    """OpenCV's thread pool at ``n`` threads inside the block (small windows: the pool costs
    more than it saves)."""
    before = cv2.getNumThreads()
    cv2.setNumThreads(n)
    try:
        yield
    finally:
        cv2.setNumThreads(before)


@contextlib.contextmanager
def _debug_writer(path: str | Path | None, fps: float, size: tuple[int, int]):
    """An mp4v writer of the debug video at ``path`` (None: no writer)."""
    if path is None:
        yield None
        return
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps if fps > 0 else 30.0, size)
    try:
        yield writer
    finally:
        writer.release()


def _check_size(info: VideoInfo, camera: PinholeCamera, path: str | Path) -> None:
    """The video's frames must have the camera config's size (px)."""
    cfg = camera.cfg
    if (info.width, info.height) != (cfg.width, cfg.height):
        raise InputError(f"video is {info.width}x{info.height} px but the camera config is "
                         f"{cfg.width}x{cfg.height} px", file=path)


def detect_video(path: str | Path, camera: PinholeCamera, *,
                 progress: Callable[[int], None] | None = None,
                 debug_video: str | Path | None = None,
                 info: VideoInfo | None = None) -> FrameDetections:
    """Detect the ball in every frame of a video (see :func:`next_blob` for where it looks).

    progress : called with 1 after each frame; debug_video : write the frames with the
    detection drawn there (.mp4); info : the video's
    :func:`~coretray_cli.vision.video.probe_video` result if already known.
    """
    from coretray_cli.vision.overlay import draw_detection

    cap, opened = open_video(path, DECODE_THREADS)      # decoded by read_frames, which releases it
    info = info if info is not None else opened
    try:
        _check_size(info, camera, path)
    except InputError:
        cap.release()
        raise
    cfg = camera.cfg
    detector = BallDetector(cfg.ball_colour, cfg.detection)
    fits = ConeBatches(camera)
    track: TrackState | None = None
    frames = read_frames(cap)
    try:
        with _opencv_threads(1), _debug_writer(debug_video, info.fps, (cfg.width, cfg.height)) as writer:
            for frame in frames:
                blob = next_blob(detector, frame, track, cfg.detection.roi_scale, cfg.width, cfg.height)
                fits.add(blob)
                track = advance_track(track, blob)
                if writer is not None:
                    writer.write(draw_detection(frame, blob, camera))
                if progress is not None:
                    progress(1)
    finally:
        frames.close()          # stops the decode thread if still running
        cap.release()           # (already released if the frames were read)
    if len(fits) == 0:
        raise InputError("the video has no frames that can be decoded", file=path)
    return fits.detections(info.fps)
