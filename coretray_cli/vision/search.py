"""Following the ball from frame to frame: where to look, and the detections of a video.

Two ways, both predicting the next position at constant velocity from the last two:

* **the outline** (the default, ``refined``; :class:`OutlineTracker`): the ball's edge is
  looked for along rays in a band around the predicted outline
  (:mod:`~coretray_cli.vision.edges`). When that fails, the colour mask is searched in a
  window around the prediction, then in the whole frame at a quarter of its pixels, and
  the outline fitted again from the blob found, all before the next frame: a ball that
  reappears is found again at most one frame after the first with 60 % of it visible.
* **the colour blob** (``contour``, ``mec``; :func:`next_blob`): the largest ball-coloured
  blob, in a tight window, then the configured window, then the whole frame; its contour's
  silhouette cone (:mod:`~coretray_cli.vision.cone`) or enclosing circle is the centre.

:func:`detect_video` runs either over every frame of a video while another thread decodes
it (:func:`coretray_cli.vision.video.read_frames`).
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
from coretray_cli.vision.edges import (N_RAYS, EdgeFinder, OutlineFit, fit_circle_known_radius,
                                       fit_outline)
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
    detector : the ball's :class:`BallDetector`; w, h : the frame's width and height (px).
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
    returns the :class:`FrameDetections` of all frames added. camera : the camera whose
    rays the cones are fitted to; batch : frames per fit (FIT_BATCH).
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


#: How far (px) the outline may lie from the one predicted at constant velocity: the
#: ball's image accelerates by less than 1 px per frame squared except at a bounce.
TRACK_UNCERTAINTY_PX = 2.5
#: How far (px, as a fraction of the radius) the outline may lie from the circle a blob
#: suggests (a blob of a half-hidden ball, or one that lost its dark limb).
BLOB_UNCERTAINTY = 0.35
#: A circle of the expected radius through at least this fraction (1) of a blob's contour
#: is the ball's (the rest of the contour cut by an occluder or by the dark limb's loss)...
BLOB_ARC_FRACTION = 0.3
#: ... and the outline lies within this (px) of it: the expected radius is good to ~1 %,
#: and the circle of a partial arc is off by a pixel or two.
ACQUIRE_BAND_PX = 3.0
#: A frame's outline is followed into the next frame if at least this fraction (1) of its
#: arc was found (the track itself decides later, with min_visible_fraction, what is found).
KEEP_COVERAGE = 0.4
#: ... if its circle's radius is within this fraction (1) of the radius expected ...
KEEP_RADIUS_TOLERANCE = 0.15
#: ... and its edge points lie within this rms (px) of the circle (motion blur makes the
#: edges along the motion a little noisier).
KEEP_RMS_PX = 1.5
#: The whole frame is searched at 1 / this resolution when the ball was lost (1).
REACQUIRE_DOWNSCALE = 2

#: How each frame's outline was found (the ``acquisition`` codes).
ACQUIRED = {"none": 0, "tracked": 1, "window": 2, "whole_frame": 3}


@dataclass
class OutlineDetections:
    """Per-frame outlines of a video (N frames, M rays each).

    edges : (N,M,2) edge points of the last pass, px (NaN where a ray found none).
    strength : (N,M) steepness of each point's fall, contrast over width (DN/px).
    on_circle : (N,M) the points on the frame's robust circle.
    unsharp : (N,M) rays with a fall at the outline too wide to locate, no point (a dark
    limb merged with its shading: seen, not measured).
    circle : (N,3) the circle's centre u, v and radius, px (NaN where no outline).
    acquisition : (N,) how the outline was found (:data:`ACQUIRED`).
    fps : frame rate (Hz); width, height : frame size (px).
    """

    edges: np.ndarray
    strength: np.ndarray
    on_circle: np.ndarray
    unsharp: np.ndarray
    circle: np.ndarray
    acquisition: np.ndarray
    fps: float
    width: int
    height: int

    @property
    def n_frames(self) -> int:
        """Number of frames N."""
        return len(self.circle)


class OutlineTracker:
    """The ball's outline frame after frame (see the module's docstring).

    prior : ``(centre px (2,), frame index) -> radius px`` the ball would have there (from
        the camera, the tray and the tilt), or None (then the last radius is used).
    """

    def __init__(self, camera: PinholeCamera, prior: Callable[[np.ndarray, int], float] | None = None):
        cfg = camera.cfg
        self.camera = camera
        self.detector = BallDetector(cfg.ball_colour, cfg.detection)
        self.finder = EdgeFinder(cfg.ball_colour, cfg.response)
        self.prior = prior
        self.roi_scale = cfg.detection.roi_scale
        self.centre: np.ndarray | None = None
        self.radius = 0.0
        self.velocity = np.zeros(2)

    def _expected_radius(self, centre: np.ndarray, k: int, fallback: float) -> float:
        if self.prior is not None:
            r = self.prior(centre, k)
            if np.isfinite(r) and r > 0:
                return float(r)
        return fallback

    def _keep(self, fit: OutlineFit | None, expected: float) -> bool:
        """Whether an outline is the ball's, well enough to follow it (px)."""
        if fit is None or fit.coverage < KEEP_COVERAGE or fit.circle.rms_px > KEEP_RMS_PX:
            return False
        return abs(fit.circle.radius / expected - 1.0) <= KEEP_RADIUS_TOLERANCE

    def _from_blob(self, frame: np.ndarray, blob: Blob | None, k: int) -> OutlineFit | None:
        """The outline fitted from a colour blob: the circle of the expected radius through
        the blob's contour (the part of it that is the ball's lit limb) first, then the
        edges in a band around that circle, or around the blob's enclosing circle."""
        if blob is None:
            return None
        r = self._expected_radius(blob.mec_centre, k, blob.mec_radius)
        circle = fit_circle_known_radius(blob.contour, r, blob.mec_centre)
        if circle is not None and circle.inliers.mean() >= BLOB_ARC_FRACTION:
            centre, band = circle.centre, ACQUIRE_BAND_PX
        else:
            centre, band = blob.mec_centre, BLOB_UNCERTAINTY * r
        r = self._expected_radius(centre, k, r)
        blur = float(np.hypot(*self.velocity)) if self.centre is not None else 0.0
        fit = fit_outline(self.finder, frame, centre, r, band, blur=blur)
        if fit is None:
            return None
        return fit if self._keep(fit, self._expected_radius(fit.circle.centre, k, r)) else None

    def step(self, frame: np.ndarray, k: int) -> tuple[OutlineFit | None, int]:
        """The outline in frame k (or None) and how it was found (:data:`ACQUIRED`)."""
        fit, how = None, ACQUIRED["none"]
        h, w = frame.shape[:2]
        if self.centre is not None:
            # the last radius predicts the next (it changes by a fraction of a pixel per
            # frame); the prior, which costs an undistortion and a ray/plane intersection,
            # is for acquisition
            pred, r = self.centre + self.velocity, self.radius
            blur = float(np.hypot(*self.velocity))
            fit = fit_outline(self.finder, frame, pred, r, TRACK_UNCERTAINTY_PX, blur=blur, refine=1)
            if self._keep(fit, r):
                how = ACQUIRED["tracked"]
            else:
                win = search_window(pred[0], pred[1], self.roi_scale * r + WINDOW_MARGIN_PX + WIDE_MOTION_FACTOR * abs(self.velocity[0]),
                                    self.roi_scale * r + WINDOW_MARGIN_PX + WIDE_MOTION_FACTOR * abs(self.velocity[1]), w, h)
                fit = self._from_blob(frame, self.detector.find(frame, win) if win else None, k)
                how = ACQUIRED["window"] if fit is not None else how
        if fit is None:
            fit = self._from_blob(frame, self.detector.find_downscaled(frame, REACQUIRE_DOWNSCALE), k)
            how = ACQUIRED["whole_frame"] if fit is not None else how
        if fit is None:
            self.centre, self.velocity = None, np.zeros(2)
            return None, how
        c = fit.circle.centre
        self.velocity = c - self.centre if self.centre is not None else np.zeros(2)
        self.centre, self.radius = c.copy(), fit.circle.radius
        return fit, how


class OutlineLog:
    """The outlines of the frames of a video, in preallocated arrays grown as needed:
    room for ``capacity`` frames at first, ``n_rays`` rays (edge points) each."""

    def __init__(self, capacity: int, n_rays: int = N_RAYS):
        self.n = 0
        self.edges = np.full((capacity, n_rays, 2), np.nan)
        self.strength = np.full((capacity, n_rays), np.nan)
        self.on_circle = np.zeros((capacity, n_rays), bool)
        self.unsharp = np.zeros((capacity, n_rays), bool)
        self.circle = np.full((capacity, 3), np.nan)
        self.acquisition = np.zeros(capacity, np.int8)

    def add(self, fit: OutlineFit | None, how: int) -> None:
        """Append the next frame's outline ``fit`` (None: none found) and ``how`` it was
        found (its :data:`ACQUIRED` code)."""
        if self.n == len(self.circle):
            for name in ("edges", "strength", "on_circle", "unsharp", "circle", "acquisition"):
                a = getattr(self, name)
                grown = np.full((2 * len(a),) + a.shape[1:], np.nan if a.dtype.kind == "f" else 0, a.dtype)
                grown[:len(a)] = a
                setattr(self, name, grown)
        if fit is not None:
            self.edges[self.n] = fit.edges.points
            self.strength[self.n] = fit.edges.contrast / fit.edges.width
            self.on_circle[self.n] = fit.circle.inliers
            self.unsharp[self.n] = fit.edges.unsharp
            self.circle[self.n] = (*fit.circle.centre, fit.circle.radius)
        self.acquisition[self.n] = how
        self.n += 1

    def detections(self, fps: float, width: int, height: int) -> OutlineDetections:
        """The :class:`OutlineDetections` of the frames added; fps : the video's frame rate
        (Hz); width, height : the frame size (px)."""
        n = self.n
        return OutlineDetections(self.edges[:n], self.strength[:n], self.on_circle[:n], self.unsharp[:n],
                                 self.circle[:n], self.acquisition[:n], fps, width, height)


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
    if not writer.isOpened():
        writer.release()
        raise InputError("cannot write the debug video here (OpenCV's mp4v writer did not open)",
                         file=path)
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


def detect_video(path: str | Path, camera: PinholeCamera, *, method: str = "refined",
                 prior: Callable[[np.ndarray, int], float] | None = None,
                 progress: Callable[[int], None] | None = None,
                 debug_video: str | Path | None = None,
                 info: VideoInfo | None = None) -> "OutlineDetections | FrameDetections":
    """Detect the ball in every frame of a video.

    path : the video file; camera : the camera that filmed it (its size the frames' size).
    method : ``refined`` (the outline, :class:`OutlineTracker`; returns
        :class:`OutlineDetections`) or ``contour`` / ``mec`` (the colour blob,
        :func:`next_blob`; returns :class:`FrameDetections`).
    prior : the radius the ball would have at a pixel in frame k (px), for the outline.
    progress : called with 1 after each frame; debug_video : write the frames with the
    detection drawn there (.mp4); info : the video's
    :func:`~coretray_cli.vision.video.probe_video` result if already known.
    """
    from coretray_cli.vision.overlay import draw_detection, draw_outline

    cap, opened = open_video(path, DECODE_THREADS)      # decoded by read_frames, which releases it
    info = info if info is not None else opened
    try:
        _check_size(info, camera, path)
    except InputError:
        cap.release()
        raise
    cfg = camera.cfg
    outline = method == "refined"
    if outline:
        tracker = OutlineTracker(camera, prior)
        log = OutlineLog(max(info.frame_count, 16))
    else:
        detector = BallDetector(cfg.ball_colour, cfg.detection)
        fits = ConeBatches(camera)
        track: TrackState | None = None
    frames = read_frames(cap)
    k = 0
    try:
        with _opencv_threads(1), _debug_writer(debug_video, info.fps, (cfg.width, cfg.height)) as writer:
            for frame in frames:
                if outline:
                    fit, how = tracker.step(frame, k)
                    log.add(fit, how)
                    drawn = draw_outline(frame, fit) if writer is not None else None
                else:
                    blob = next_blob(detector, frame, track, cfg.detection.roi_scale, cfg.width, cfg.height)
                    fits.add(blob)
                    track = advance_track(track, blob)
                    drawn = draw_detection(frame, blob, camera) if writer is not None else None
                if writer is not None:
                    writer.write(drawn)
                k += 1
                if progress is not None:
                    progress(1)
    finally:
        frames.close()          # stops the decode thread if still running
        cap.release()           # (already released if the frames were read)
    if k == 0:
        raise InputError("the video has no frames that can be decoded", file=path)
    if outline:
        return log.detections(info.fps, cfg.width, cfg.height)
    return fits.detections(info.fps)
