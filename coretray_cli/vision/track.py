"""The `track` stage: ball angle theta(t) from a video of the tray and the tilt log.

Per frame (paper Sec. II-B, docs/model.md, camera): colour mask -> largest blob -> centre ray
(:mod:`coretray_cli.vision.detect`); then, in one vectorised pass over all frames, the
ray meets the plane of ball centres ``z_tray = h`` tilted by phi(t) (from the hall log at
the frame's time), and the tray point found there gives theta through the tray geometry.
Frames without a plausible ball (none found, wrong apparent size, off the path) are
flagged ``found = False`` with theta NaN; gaps are never filled.

Times: frame k is at ``time_offset + k / fps`` on the hall log's clock (``time_offset`` is
the hall time of frame 0), and ``time`` is stored on that clock so that phi and theta share
one time axis with the simulation.
"""

from __future__ import annotations

import queue
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator

import cv2
import numpy as np

from coretray_cli.config.camera import CameraConfig
from coretray_cli.errors import InputError
from coretray_cli.io.artifacts import Dataset
from coretray_cli.vision.camera import PinholeCamera
from coretray_cli.vision.detect import CENTRE_METHODS, BallDetector, fit_cones


@dataclass
class VideoInfo:
    """What OpenCV reports about a video before decoding it."""

    fps: float
    frame_count: int
    width: int
    height: int


def open_video(path: str | Path, decode_threads: int = 0) -> tuple[cv2.VideoCapture, VideoInfo]:
    """Open a video for decoding and read its frame rate, length and size.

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
    """Open a video and read its frame rate, length and size; unreadable -> InputError."""
    cap, info = open_video(path)
    cap.release()
    return info


#: FFmpeg threads of the tracker's decoder. One: frame-threaded decoding of the 640x480
#: mp4v videos costs more CPU per frame than a single thread (measured 0.39..0.45 against
#: 0.36 ms, the more the idler the machine), and the tracker needs the other core for the
#: detection running beside the decode thread; on a loaded machine throughput follows
#: the total CPU time per frame.
DECODE_THREADS = 1


def read_frames(source: str | Path | cv2.VideoCapture, prefetch: int = 2, chunk: int = 2,
                decode_threads: int = DECODE_THREADS) -> Iterator[np.ndarray]:
    """Decoded BGR frames of a video (a path, or a capture from :func:`open_video`, which
    is released at the end), decoded ahead in a background thread.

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


#: Frames whose silhouette cones are fitted together (vectorised) while the video is read.
FIT_BATCH = 256


@dataclass
class FrameDetections:
    """Per-frame detections of a video (N frames); NaN where no blob was found.

    pixel_mec, radius_mec : minimum enclosing circle centre (N,2) and radius (N,), px.
    pixel_refined : image of the fitted cone axis, i.e. of the ball's centre (N,2), px.
    axis_refined : that axis as a unit ray in the camera frame (N,3).
    half_angle : the fitted cone's half-angle beta (N,), rad.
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
        return len(self.radius_mec)


def _window(u: float, v: float, rx: float, ry: float, w: int, h: int):
    """Search window (x0, y0, x1, y1) px of half-sizes (rx, ry) around (u, v), in the frame."""
    x0, y0 = int(max(u - rx, 0)), int(max(v - ry, 0))
    x1, y1 = int(min(u + rx + 1, w)), int(min(v + ry + 1, h))
    return (x0, y0, x1, y1) if x1 - x0 > 4 and y1 - y0 > 4 else None


def _next_blob(detector: BallDetector, frame: np.ndarray, track, scale: float, w: int, h: int):
    """The ball's blob in the next frame after the detection ``track`` = (u, v, r, du, dv) px
    (None: the ball was lost), searched around the position predicted at constant velocity.

    The pixels searched are most of a frame's detection cost, so the search widens only as
    needed: (1) a tight window, the last radius plus 4 px plus half the last motion along
    each image axis, accepted if the blob lies inside it and is at least 0.8 times the last
    radius (not a fragment); (2) the configured window, ``roi_scale`` radii plus 4 px plus
    1.5 times the last motion along each axis; (3) the whole frame. A blob cut by a window's
    edge moves on to the next step.
    """
    if track is not None:
        u, v, r, du, dv = track
        u, v, adu, adv = u + du, v + dv, abs(du), abs(dv)
        win = _window(u, v, r + 4.0 + 0.5 * adu, r + 4.0 + 0.5 * adv, w, h)
        if win is not None:
            blob = detector.find(frame, win)
            if blob is not None and not blob.touches_window and blob.mec_radius >= 0.8 * r:
                return blob
        rs = scale * r + 4.0
        win = _window(u, v, rs + 1.5 * adu, rs + 1.5 * adv, w, h)
        if win is not None:
            blob = detector.find(frame, win)
            if blob is not None and not blob.touches_window:
                return blob
    return detector.find(frame)


def detect_video(path: str | Path, camera: PinholeCamera, *,
                 progress: Callable[[int], None] | None = None,
                 debug_video: str | Path | None = None,
                 info: VideoInfo | None = None) -> FrameDetections:
    """Detect the ball in every frame of a video (see :mod:`coretray_cli.vision.detect`).

    After a detection the next frame is searched around the position predicted from the
    last two detections, in a tight window first, then in a window of half-size
    ``roi_scale`` ball radii plus 1.5 times the last frame-to-frame motion (per image axis);
    a miss there, or a blob cut by the window's edge, falls back to searching the whole
    frame (the largest ball-coloured blob of the frame); see :func:`_next_blob`.
    ``info`` is the video's :func:`probe_video` result if already known.
    """
    cap, opened = open_video(path, DECODE_THREADS)      # decoded by read_frames, which releases it
    info = info if info is not None else opened
    cfg = camera.cfg
    detector = BallDetector(cfg.ball_colour, cfg.detection)
    if (info.width, info.height) != (cfg.width, cfg.height):
        cap.release()
        raise InputError(f"video is {info.width}x{info.height} px but the camera config is "
                         f"{cfg.width}x{cfg.height} px", file=path)
    w, h = cfg.width, cfg.height
    n = 0
    mec, radius, axis, beta = [], [], [], []
    pending: list = []                      # (frame index, blob) awaiting their cone fit

    def fit_pending() -> None:
        """Cone fits of the pending blobs, in one vectorised batch (bounded memory)."""
        first = len(radius)
        mec.extend([(np.nan, np.nan)] * (n - first))
        radius.extend([np.nan] * (n - first))
        axis.extend([(np.nan,) * 3] * (n - first))
        beta.extend([np.nan] * (n - first))
        cones = fit_cones(camera, [b.contour for _, b in pending], (w, h))
        for (k, b), cone in zip(pending, cones):
            if cone is not None:
                mec[k], radius[k], axis[k], beta[k] = b.mec_centre, b.mec_radius, cone.axis, cone.half_angle
        pending.clear()

    track: tuple[float, float, float, float, float] | None = None     # u, v, r, du, dv (px)
    scale = cfg.detection.roi_scale
    writer = None
    frames = read_frames(cap)
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)        # small windows: OpenCV's thread pool costs more than it saves
    try:
        if debug_video is not None:
            Path(debug_video).parent.mkdir(parents=True, exist_ok=True)
            writer = cv2.VideoWriter(str(debug_video), cv2.VideoWriter_fourcc(*"mp4v"),
                                     info.fps if info.fps > 0 else 30.0, (w, h))
        for frame in frames:
            blob = _next_blob(detector, frame, track, scale, w, h)
            if blob is not None:
                pending.append((n, blob))
            n += 1
            if len(pending) >= FIT_BATCH:
                fit_pending()
            if blob is None:
                track = None
            else:
                u, v = float(blob.mec_centre[0]), float(blob.mec_centre[1])
                du, dv = (u - track[0], v - track[1]) if track is not None else (0.0, 0.0)
                track = (u, v, blob.mec_radius, du, dv)
            if writer is not None:
                writer.write(_draw(frame, blob, camera))
            if progress is not None:
                progress(1)
    finally:
        frames.close()          # stops the decode thread if still running
        cap.release()           # (already released if the frames were read)
        cv2.setNumThreads(threads)
        if writer is not None:
            writer.release()
    if n == 0:
        raise InputError("the video has no frames that can be decoded", file=path)
    fit_pending()
    axis_arr = np.array(axis, float)
    pixel_refined = camera.project(camera.t + axis_arr @ camera.R.T)
    return FrameDetections(np.array(mec, float), np.array(radius, float), pixel_refined, axis_arr,
                           np.array(beta, float), info.fps, w, h)


def _draw(frame: np.ndarray, blob, camera: PinholeCamera) -> np.ndarray:
    """The frame with the blob's contour (yellow), enclosing circle (green) and the refined
    centre (cyan cross)."""
    out = frame.copy()
    cone = fit_cones(camera, [blob.contour], (camera.width, camera.height))[0] if blob else None
    if blob is not None:
        cv2.polylines(out, [blob.contour.reshape(-1, 1, 2).astype(np.int32)], True, (0, 255, 255), 1)
        c = (int(round(blob.mec_centre[0] * 16)), int(round(blob.mec_centre[1] * 16)))
        cv2.circle(out, c, int(round(blob.mec_radius * 16)), (0, 255, 0), 1, cv2.LINE_AA, 4)
    if cone is not None:
        ref = camera.project(camera.t + camera.R @ cone.axis)[0]
        p = (int(round(ref[0])), int(round(ref[1])))
        cv2.drawMarker(out, p, (255, 255, 0), cv2.MARKER_CROSS, 9, 1, cv2.LINE_AA)
    else:
        cv2.putText(out, "no ball", (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 255), 1, cv2.LINE_AA)
    return out


# ---------------------------------------------------------------------------------------
# rays -> theta
# ---------------------------------------------------------------------------------------
@dataclass
class PlanePoints:
    """Ray / plane-of-centres intersections for N frames."""

    world: np.ndarray          # (N,3) m
    tray: np.ndarray           # (N,3) m, tray frame (z = h)
    distance: np.ndarray       # (N,) camera centre to the point, m


def intersect_centre_plane(camera: PinholeCamera, rays_world: np.ndarray, phi: np.ndarray,
                           h: float) -> PlanePoints:
    """Meet each world ray (N,3) with the plane ``z_tray = h`` of the tray tilted by phi (N,).

    The plane's world normal is ``Rx(phi) e_z``; rays parallel to it or meeting it behind
    the camera give NaN.
    """
    d = np.atleast_2d(rays_world)
    phi = np.asarray(phi, dtype=float)
    n = np.stack([np.zeros_like(phi), -np.sin(phi), np.cos(phi)], axis=1)
    denom = np.einsum("ij,ij->i", n, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (h - n @ camera.t) / denom
    s = np.where((np.abs(denom) > 1e-9) & (s > 0), s, np.nan)
    world = camera.t + s[:, None] * d
    c, sn = np.cos(phi), np.sin(phi)
    tray = np.stack([world[:, 0], c * world[:, 1] + sn * world[:, 2],
                     -sn * world[:, 1] + c * world[:, 2]], axis=1)       # Rx(phi)^T world
    return PlanePoints(world, tray, s)


def expected_mec_radius(camera: PinholeCamera, rays_camera: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """Semi-major axis (px) of the image of a sphere of half-angle beta seen along rays_camera.

    A sphere off the optical axis by gamma images (undistorted) as an ellipse spanning
    ``tan(gamma - beta) .. tan(gamma + beta)`` radially; its minimum enclosing circle has
    that half-span as radius.
    """
    f = 0.5 * (camera.cfg.fx + camera.cfg.fy)
    gamma = np.arccos(np.clip(rays_camera[:, 2], -1.0, 1.0))
    return 0.5 * f * (np.tan(gamma + beta) - np.tan(gamma - beta))


@dataclass
class TrackResult:
    """theta(t) from a video: the `track` artifact's datasets (see :func:`to_datasets`)."""

    time: np.ndarray
    pixel: np.ndarray
    radius_px: np.ndarray
    found: np.ndarray
    theta: np.ndarray
    phi: np.ndarray
    ball_position: np.ndarray
    path_residual: np.ndarray
    centre: str
    fps: float
    time_offset: float
    rejected: dict[str, int]

    @property
    def found_fraction(self) -> float:
        return float(np.mean(self.found)) if len(self.found) else 0.0

    def to_datasets(self) -> dict[str, Dataset]:
        """Name -> :class:`Dataset` with units, as written to ``track.h5``."""
        return {
            "time": Dataset(self.time, "s", "frame time on the hall log's clock"),
            "pixel": Dataset(self.pixel, "px", f"ball centre in the image ({self.centre} estimate), (u, v)"),
            "radius_px": Dataset(self.radius_px, "px", "radius of the blob's minimum enclosing circle"),
            "found": Dataset(self.found, "1", "a plausible ball was found in the frame"),
            "theta": Dataset(self.theta, "rad", "ball angle theta on the path; NaN where not found"),
            "phi": Dataset(self.phi, "rad", "tray tilt phi at the frame time (hall log)"),
            "ball_position": Dataset(self.ball_position, "m",
                                     "ball centre in the world, Rx(phi) p(theta); NaN where not found"),
            "path_residual": Dataset(self.path_residual, "m",
                                     "distance of the ray/plane point from the path p(theta)"),
        }


def recover_theta(camera: PinholeCamera, geometry: Any, det: FrameDetections, time: np.ndarray,
                  phi: np.ndarray, centre: str = "refined") -> TrackResult:
    """theta per frame from the detections, the tilt phi (rad) at each frame and the tray.

    geometry : a :class:`~coretray_cli.tray.geometry.TrayGeometry` (h, p(theta), its inverse).
    centre : ``"refined"`` (silhouette-cone axis, default) or ``"mec"`` (the paper's minimum
        enclosing circle centre).
    """
    if centre not in CENTRE_METHODS:
        raise InputError(f"unknown centre method {centre!r}; use one of {', '.join(CENTRE_METHODS)}",
                         field="centre")
    cfg = camera.cfg
    R_B = float(geometry.cfg.ball.radius)
    blob = np.isfinite(det.radius_mec)
    if centre == "refined":
        pixel = det.pixel_refined
        rays_cam = det.axis_refined
    else:
        pixel = det.pixel_mec
        rays_cam = np.full((det.n_frames, 3), np.nan)
        rays_cam[blob] = camera.rays_camera(pixel[blob])
    rays_world = rays_cam @ camera.R.T
    pts = intersect_centre_plane(camera, rays_world, phi, geometry.h)
    theta = np.full(det.n_frames, np.nan)
    ok = blob & np.isfinite(pts.distance)
    theta[ok] = geometry.theta_from_tray_point(pts.tray[ok])
    on_path = np.full((det.n_frames, 3), np.nan)
    on_path[ok] = geometry.ball_center_tray(theta[ok])
    residual = np.linalg.norm(pts.tray - on_path, axis=1)
    # plausibility: apparent size of a ball of radius R_B at the recovered distance
    beta_expected = np.arcsin(np.clip(R_B / pts.distance, 0.0, 1.0))
    if centre == "refined":
        size_ratio = det.half_angle / beta_expected
    else:
        size_ratio = det.radius_mec / expected_mec_radius(camera, rays_cam, beta_expected)
    tol = cfg.detection
    good_size = np.abs(size_ratio - 1.0) <= tol.radius_tolerance
    good_path = residual <= tol.path_tolerance * R_B
    lo, hi = geometry.theta_limits
    margin = 0.1
    in_range = (theta >= lo - margin) & (theta <= hi + margin)
    found = ok & good_size & good_path & in_range
    rejected = {"no_ball": int((~blob).sum()),
                "size": int((ok & ~good_size).sum()),
                "off_path": int((ok & good_size & ~(good_path & in_range)).sum())}
    theta = np.where(found, theta, np.nan)
    position = np.full((det.n_frames, 3), np.nan)
    if found.any():
        position[found] = geometry.ball_center_world(theta[found], phi[found])
    return TrackResult(time=np.asarray(time, float), pixel=pixel, radius_px=det.radius_mec,
                       found=found, theta=theta, phi=np.asarray(phi, float), ball_position=position,
                       path_residual=residual, centre=centre, fps=det.fps, time_offset=float(time[0]),
                       rejected=rejected)


def frame_times(n_frames: int, fps: float, time_offset: float) -> np.ndarray:
    """Hall-clock time (s) of each frame: ``time_offset + k / fps``."""
    return time_offset + np.arange(n_frames) / fps


def check_tilt_coverage(tilt_t: np.ndarray, t0: float, t1: float, hall_path: Any) -> None:
    """The hall log must cover the video's span [t0, t1] (s, hall clock)."""
    if len(tilt_t) < 2 or t0 < tilt_t[0] - 1e-9 or t1 > tilt_t[-1] + 1e-9:
        span = f"{tilt_t[0]:.3f}..{tilt_t[-1]:.3f} s" if len(tilt_t) else "nothing"
        raise InputError(f"the hall log covers {span} but the video spans {t0:.3f}..{t1:.3f} s "
                         f"on its clock (check time_offset)", file=hall_path)


def run_track(video: str | Path, camera_cfg: CameraConfig, tray_cfg: Any, hall: str | Path,
              time_offset: float, *, centre: str = "refined",
              progress: Callable[[int], None] | None = None,
              debug_video: str | Path | None = None, info: VideoInfo | None = None) -> TrackResult:
    """The whole `track` stage: detect, read the tilt at the frame times, recover theta.

    video : the video file; hall : the tilt log (CSV t, counts | phi, or a track artifact);
    time_offset : hall-log time of frame 0 (s); centre : "refined" | "mec";
    info : the video's :func:`probe_video` result if already known.
    """
    from coretray_cli.tray.geometry import TrayGeometry
    from coretray_cli.tray.tilt import read_tilt_log

    info = info if info is not None else probe_video(video)
    if not info.fps > 0:
        raise InputError("the video does not state its frame rate", file=video)
    log = read_tilt_log(hall, tray_cfg)
    t_log = np.asarray(log.t, float)
    check_tilt_coverage(t_log, time_offset, time_offset + (info.frame_count - 1) / info.fps, hall)
    camera = PinholeCamera(camera_cfg)
    det = detect_video(video, camera, progress=progress, debug_video=debug_video, info=info)
    t = frame_times(det.n_frames, det.fps, time_offset)
    check_tilt_coverage(t_log, t[0], t[-1], hall)
    phi = np.asarray(log.smooth().phi(t), float)
    return recover_theta(camera, TrayGeometry(tray_cfg), det, t, phi, centre)
