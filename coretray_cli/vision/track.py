"""The `track` stage: ball angle theta(t) from a video of the tray and the tilt log.

Per frame (paper Sec. II-B, docs/model.md, camera) the ball's outline is found to sub-pixel
accuracy along rays in a chroma image (:mod:`~coretray_cli.vision.edges`), followed from
frame to frame and re-acquired through the colour mask when lost
(:mod:`~coretray_cli.vision.search`). Then, for all frames at once: the sphere of the
ball's known radius on the plane of ball centres (tilted by phi(t) from the hall log) is
fitted to each outline, robustly, and the share of the outline's arc it explains is the
frame's ``visible_fraction`` (:mod:`~coretray_cli.vision.sphere_fit`). With most of the
outline seen, the free silhouette cone of those points (:mod:`~coretray_cli.vision.cone`)
gives the ray through the ball's centre, which meets the plane of centres where the tray
geometry gives theta (:mod:`~coretray_cli.vision.geometry`); with part of it hidden, theta
comes from the ball of known radius on its path fitted to the visible arc; with less than
``min_visible_fraction`` seen, the frame has no ball. Frames without a plausible ball are
flagged ``found = False`` with theta NaN; gaps are never filled.

``--centre contour`` and ``mec`` track the colour blob instead (the tracker before the
outline: the cone of the mask's contour, and the paper's minimum enclosing circle).

Times: frame k is at ``time_offset + k / fps`` on the hall log's clock (``time_offset`` is
the hall time of frame 0), and ``time`` is stored on that clock so that phi and theta share
one time axis with the simulation.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from coretray_cli.config.camera import CameraConfig
from coretray_cli.errors import InputError
from coretray_cli.io.artifacts import Dataset
from coretray_cli.vision.camera import PinholeCamera
from coretray_cli.vision.cone import fit_cones
from coretray_cli.vision.geometry import (BallPrior, expected_half_angle, expected_mec_radius,
                                          intersect_centre_plane)
from coretray_cli.vision.search import FrameDetections, OutlineDetections, detect_video
from coretray_cli.vision.sphere_fit import fit_on_path, fit_on_plane
from coretray_cli.vision.video import VideoInfo, probe_video

#: The ball-centre estimates: the outline's silhouette cone (default), the colour mask's
#: contour's cone, and the paper's minimum enclosing circle of the mask.
CENTRE_METHODS = ("refined", "contour", "mec")
#: The free silhouette cone gives theta when at least this fraction (1) of the outline's
#: arc is measured (edge points on the ball); with less, its size and its position along the hidden side trade against
#: each other and the ball of known radius on its path is fitted instead.
FREE_FIT_VISIBLE = 0.8
#: Largest rms distance (px) of an outline's points from the ball fitted to them: on
#: hostile footage (Bayer mosaic, mp4v blocks, motion blur) they scatter by 0.6-0.9 px;
#: a sphere of the wrong size or place leaves more.
MAX_OUTLINE_RMS_PX = 1.5
#: Least weight of an outline point in the fits (1, relative to the frame's steepest).
MIN_POINT_WEIGHT = 0.05
#: How theta was obtained in a frame (the ``fit`` dataset).
FIT_KINDS = {"none": 0, "cone": 1, "path": 2}
#: Recovered theta may lie this far outside the tray's limits (rad) before the frame is
#: refused as off the path: a ball resting against a stop, seen with a little tracking
#: error, must stay found; 0.1 rad is 2 cm of travel at R = 0.2 m.
THETA_LIMIT_MARGIN = 0.1


@dataclass
class TrackResult:
    """theta(t) from a video: the `track` artifact (:meth:`datasets`, :meth:`attrs`).

    time (s), pixel (px), radius_px (px), half_angle (rad), found, theta (rad), phi (rad),
    ball_position (m), path_residual (m), visible_fraction (1), measured_fraction (1),
    outline_rms_px (px), fit (:data:`FIT_KINDS`), per frame; rejected: counts of the frames without a ball by
    reason.
    """

    time: np.ndarray
    pixel: np.ndarray
    radius_px: np.ndarray
    half_angle: np.ndarray
    found: np.ndarray
    theta: np.ndarray
    phi: np.ndarray
    ball_position: np.ndarray
    path_residual: np.ndarray
    visible_fraction: np.ndarray
    measured_fraction: np.ndarray
    outline_rms_px: np.ndarray
    fit: np.ndarray
    centre: str
    fps: float
    time_offset: float
    rejected: dict[str, int]

    @property
    def found_fraction(self) -> float:
        """Share of the frames with a ball found (1)."""
        return float(np.mean(self.found)) if len(self.found) else 0.0

    def attrs(self) -> dict[str, Any]:
        """The artifact's own attributes: centre method, fps (Hz), time_offset (s), frames,
        found_fraction (1) and the rejection counts."""
        return {"centre": self.centre, "fps": self.fps, "time_offset": self.time_offset,
                "frames": len(self.found), "found_fraction": self.found_fraction,
                "rejected": dict(self.rejected)}

    def datasets(self) -> dict[str, Dataset]:
        """Name -> :class:`Dataset` with units, as written to ``track.h5``."""
        return {
            "time": Dataset(self.time, "s", "frame time on the hall log's clock"),
            "pixel": Dataset(self.pixel, "px", f"ball centre in the image ({self.centre} estimate), (u, v)"),
            "radius_px": Dataset(self.radius_px, "px", "apparent radius of the ball, f tan(half_angle) "
                                 "(the enclosing circle's for mec)"),
            "half_angle": Dataset(self.half_angle, "rad", "half-angle beta of the ball's silhouette cone"),
            "found": Dataset(self.found, "1", "a plausible ball was found in the frame"),
            "theta": Dataset(self.theta, "rad", "ball angle theta on the path; NaN where not found"),
            "phi": Dataset(self.phi, "rad", "tray tilt phi at the frame time (hall log)"),
            "ball_position": Dataset(self.ball_position, "m",
                                     "ball centre in the world, Rx(phi) p(theta); NaN where not found"),
            "path_residual": Dataset(self.path_residual, "m",
                                     "distance of the ray/plane point from the path p(theta)"),
            "visible_fraction": Dataset(self.visible_fraction, "1",
                                        "share of the outline's arc seen: edge points on the fitted ball and "
                                        "falls too wide to locate (1 for the blob methods)"),
            "measured_fraction": Dataset(self.measured_fraction, "1",
                                         "share of the outline's arc measured: edge points on the fitted ball "
                                         "(1 for the blob methods)"),
            "outline_rms_px": Dataset(self.outline_rms_px, "px",
                                      "rms distance of the outline points from the fitted ball"),
            "fit": Dataset(self.fit, "1", "how theta was found: 0 none, 1 free silhouette cone, "
                                          "2 ball of known radius on its path"),
        }


@dataclass
class _Rays:
    """theta of N centre rays: the tray point, the path residual and the distance."""

    theta: np.ndarray
    residual: np.ndarray
    distance: np.ndarray
    ok: np.ndarray


def _theta_of_rays(camera: PinholeCamera, geometry: Any, rays_cam: np.ndarray, phi: np.ndarray) -> _Rays:
    """theta (rad) where the camera-frame rays (N,3) meet the plane of centres, with the
    distance of that point from the path (m) and from the camera (m)."""
    n = len(rays_cam)
    pts = intersect_centre_plane(camera, rays_cam @ camera.R.T, phi, geometry.h)
    theta = np.full(n, np.nan)
    ok = np.isfinite(pts.distance)
    theta[ok] = geometry.theta_from_tray_point(pts.tray[ok])
    on_path = np.full((n, 3), np.nan)
    on_path[ok] = geometry.ball_center_tray(theta[ok])
    return _Rays(theta, np.linalg.norm(pts.tray - on_path, axis=1), pts.distance, ok)


def _in_range(geometry: Any, theta: np.ndarray) -> np.ndarray:
    lo, hi = geometry.theta_limits
    return (theta >= lo - THETA_LIMIT_MARGIN) & (theta <= hi + THETA_LIMIT_MARGIN)


def recover_theta(camera: PinholeCamera, geometry: Any, det: OutlineDetections | FrameDetections,
                  time: np.ndarray, phi: np.ndarray, centre: str = "refined") -> TrackResult:
    """theta per frame from the detections, the tilt phi (rad) at each frame and the tray.

    camera : the camera; time : (N,) frame times on the hall clock (s).
    geometry : a :class:`~coretray_cli.tray.geometry.TrayGeometry` (h, p(theta), its inverse).
    det : outlines (``refined``) or colour blobs (``contour``, ``mec``) of the frames.
    centre : for colour blobs, the centre from the contour's cone (``contour``) or the
    enclosing circle (``mec``); one of CENTRE_METHODS.
    """
    if centre not in CENTRE_METHODS:
        raise InputError(f"unknown centre method {centre!r}; use one of {', '.join(CENTRE_METHODS)}",
                         field="centre")
    if isinstance(det, OutlineDetections):
        return _from_outlines(camera, geometry, det, np.asarray(time, float), np.asarray(phi, float))
    return _from_blobs(camera, geometry, det, np.asarray(time, float), np.asarray(phi, float), centre)


def _from_blobs(camera: PinholeCamera, geometry: Any, det: FrameDetections, time: np.ndarray,
                phi: np.ndarray, centre: str) -> TrackResult:
    """theta from the colour blobs: the contour's cone axis or the enclosing circle's centre."""
    cfg = camera.cfg
    R_B = float(geometry.cfg.ball.radius)
    blob = np.isfinite(det.radius_mec)
    if centre == "mec":
        pixel = det.pixel_mec
        rays_cam = np.full((det.n_frames, 3), np.nan)
        rays_cam[blob] = camera.rays_camera(pixel[blob])
    else:
        pixel, rays_cam = det.pixel_refined, det.axis_refined
    rays = _theta_of_rays(camera, geometry, rays_cam, phi)
    ok = blob & rays.ok
    # plausibility: apparent size of a ball of radius R_B at the recovered distance
    beta_expected = expected_half_angle(rays.distance, R_B)
    if centre == "mec":
        size_ratio = det.radius_mec / expected_mec_radius(camera, rays_cam, beta_expected)
    else:
        size_ratio = det.half_angle / beta_expected
    tol = cfg.detection
    good_size = np.abs(size_ratio - 1.0) <= tol.radius_tolerance
    good_path = (rays.residual <= tol.path_tolerance * R_B) & _in_range(geometry, rays.theta)
    found = ok & good_size & good_path
    rejected = {"no_ball": int((~blob).sum()), "hidden": 0, "size": int((ok & ~good_size).sum()),
                "off_path": int((ok & good_size & ~good_path).sum())}
    return _result(geometry, time, phi, pixel, det.radius_mec if centre == "mec" else
                   0.5 * (cfg.fx + cfg.fy) * np.tan(det.half_angle), det.half_angle, found,
                   rays.theta, rays.residual, np.where(blob, 1.0, 0.0), np.where(blob, 1.0, 0.0),
                   np.full(len(time), np.nan),
                   np.where(found, FIT_KINDS["cone"], FIT_KINDS["none"]), centre, det.fps, rejected)


def _point_weights(strength: np.ndarray) -> np.ndarray:
    """Weights (N,M) of the outline points in the fits: each point's steepness relative to
    the steepest of its frame, at least MIN_POINT_WEIGHT. A point's position scatters
    inversely with its fall's steepness; the weak falls of a dark limb or of the
    terminator's junction with it count for less."""
    s = np.where(np.isfinite(strength), strength, 0.0)
    top = np.maximum(s.max(axis=1, keepdims=True), 1e-9)
    return np.where(np.isfinite(strength), np.maximum(s / top, MIN_POINT_WEIGHT), 0.0)


@dataclass
class OutlineCones:
    """What the outlines of N frames (M rays) say whatever the camera's pose is trusted for:
    the points' rays (N,M,3, camera frame) and weights (N,M), the ball of known radius on
    the plane of centres fitted to them (its inliers), the share of the rays (N,) that see
    the ball's outline (``visible``: its inliers and the unsharp rays, the frame's
    visible_fraction) and that measure it (``measured``: its inliers), the frames ``seen``,
    and the free silhouette cone of those inliers: axis (N,3, camera frame), half-angle
    beta (N,) rad, rms (N,) px; NaN where the frame has no outline or too little of it."""

    rays: np.ndarray
    weights: np.ndarray
    plane: Any
    visible: np.ndarray
    measured: np.ndarray
    seen: np.ndarray
    axis: np.ndarray
    beta: np.ndarray
    rms_px: np.ndarray


def fit_outlines(camera: PinholeCamera, geometry: Any, det: OutlineDetections, phi: np.ndarray) -> OutlineCones:
    """The balls of known radius and the free cones of a video's outlines ``det`` (see
    :class:`OutlineCones`) seen by ``camera``; ``geometry`` the tray's
    :class:`~coretray_cli.tray.geometry.TrayGeometry` (h, R_B); phi (N,) rad is the tilt at
    each frame."""
    cfg = camera.cfg
    n, m = det.edges.shape[:2]
    R_B = float(geometry.cfg.ball.radius)
    flat = det.edges.reshape(-1, 2)
    fin = np.isfinite(flat[:, 0])
    rays = np.full((n * m, 3), np.nan)
    if fin.any():
        rays[fin] = camera.rays_camera(flat[fin])
    rays = rays.reshape(n, m, 3)
    has = np.isfinite(det.circle[:, 0])
    axis0 = np.tile([0.0, 0.0, 1.0], (n, 1))
    if has.any():
        axis0[has] = camera.rays_camera(det.circle[has, :2])
    weights = _point_weights(det.strength)
    plane = fit_on_plane(camera, rays, phi, geometry.h, R_B, axis0, use=det.on_circle, weights=weights)
    measured = np.where(has, plane.inliers.sum(axis=1) / m, 0.0)
    visible = np.where(has, (plane.inliers | det.unsharp).sum(axis=1) / m, 0.0)
    seen = has & (visible >= cfg.detection.min_visible_fraction) & np.isfinite(plane.rms_px)
    axis, beta, rms = np.full((n, 3), np.nan), np.full(n, np.nan), np.full(n, np.nan)
    idx = np.flatnonzero(seen)
    cones = fit_cones(camera, [det.edges[k][plane.inliers[k]] for k in idx],
                      weights=[weights[k][plane.inliers[k]] for k in idx])
    for k, cone in zip(idx, cones):
        if cone is not None:
            axis[k], beta[k], rms[k] = cone.axis, cone.half_angle, cone.rms_px
    return OutlineCones(rays, weights, plane, visible, measured, seen, axis, beta, rms)


def _from_outlines(camera: PinholeCamera, geometry: Any, det: OutlineDetections, time: np.ndarray,
                   phi: np.ndarray) -> TrackResult:
    """theta from the outlines (see the module's docstring)."""
    cfg = camera.cfg
    n = det.n_frames
    R_B = float(geometry.cfg.ball.radius)
    f = 0.5 * (cfg.fx + cfg.fy)
    oc = fit_outlines(camera, geometry, det, phi)
    free = _theta_of_rays(camera, geometry, oc.axis, phi)
    size_ratio = oc.beta / expected_half_angle(free.distance, R_B)
    tol = cfg.detection
    good_size = np.abs(size_ratio - 1.0) <= tol.radius_tolerance
    good_path = (free.residual <= tol.path_tolerance * R_B) & _in_range(geometry, free.theta)
    use_free = oc.seen & (oc.measured >= FREE_FIT_VISIBLE) & free.ok & good_size & good_path
    # the ball of known radius on its path, where the free cone is not to be trusted
    need = oc.seen & ~use_free
    theta = np.where(use_free, free.theta, np.nan)
    axis, beta = oc.axis.copy(), oc.beta.copy()
    rms = np.where(use_free, oc.rms_px, oc.plane.rms_px)
    kind = np.where(use_free, FIT_KINDS["cone"], FIT_KINDS["none"])
    if need.any():
        start = _theta_of_rays(camera, geometry, oc.plane.axis[need], phi[need]).theta
        path = fit_on_path(camera, geometry, oc.rays[need], phi[need], start,
                           use=oc.plane.inliers[need], weights=oc.weights[need])
        ok = np.isfinite(path.theta) & (path.rms_px <= MAX_OUTLINE_RMS_PX) & _in_range(geometry, path.theta)
        sel = np.flatnonzero(need)[ok]
        theta[sel], axis[sel], rms[sel] = path.theta[ok], path.axis[ok], path.rms_px[ok]
        beta[sel] = expected_half_angle(np.linalg.norm(path.centre_world[ok] - camera.t, axis=1), R_B)
        kind[sel] = FIT_KINDS["path"]
    found = np.isfinite(theta)
    residual = np.where(kind == FIT_KINDS["path"], 0.0, free.residual)
    pixel = np.full((n, 2), np.nan)
    if found.any():
        pixel[found] = camera.project(camera.t + axis[found] @ camera.R.T)
    has = np.isfinite(det.circle[:, 0])
    rejected = {"no_ball": int((~has).sum()), "hidden": int((has & ~oc.seen).sum()),
                "size": int((oc.seen & ~found & ~good_size).sum()),
                "off_path": int((oc.seen & ~found & good_size).sum())}
    return _result(geometry, time, phi, pixel, f * np.tan(beta), beta, found, theta, residual,
                   oc.visible, oc.measured, rms, kind, "refined", det.fps, rejected)


def _result(geometry: Any, time, phi, pixel, radius_px, half_angle, found, theta, residual,
            visible, measured, rms, kind, centre: str, fps: float, rejected: dict[str, int]) -> TrackResult:
    """A :class:`TrackResult` with NaN wherever the frame has no ball."""
    theta = np.where(found, theta, np.nan)
    position = np.full((len(theta), 3), np.nan)
    if found.any():
        position[found] = geometry.ball_center_world(theta[found], phi[found])
    nan_if = lambda a: np.where(found if np.ndim(a) == 1 else found[:, None], a, np.nan)
    return TrackResult(time=time, pixel=nan_if(pixel), radius_px=nan_if(radius_px),
                       half_angle=nan_if(half_angle), found=found, theta=theta, phi=phi,
                       ball_position=position, path_residual=residual, visible_fraction=visible,
                       measured_fraction=measured,
                       outline_rms_px=rms, fit=np.where(found, kind, FIT_KINDS["none"]).astype(np.int8),
                       centre=centre, fps=fps, time_offset=float(time[0]), rejected=rejected)


def frame_times(n_frames: int, fps: float, time_offset: float) -> np.ndarray:
    """Hall-clock time (s) of each of ``n_frames`` frames: ``time_offset + k / fps``."""
    return time_offset + np.arange(n_frames) / fps


def check_tilt_coverage(tilt_t: np.ndarray, t0: float, t1: float, hall_path: Any) -> None:
    """The hall log (sample times ``tilt_t``, s; its file ``hall_path``, named in the error)
    must cover the video's span [t0, t1] (s, hall clock)."""
    if len(tilt_t) < 2 or t0 < tilt_t[0] - 1e-9 or t1 > tilt_t[-1] + 1e-9:
        span = f"{tilt_t[0]:.3f}..{tilt_t[-1]:.3f} s" if len(tilt_t) else "nothing"
        raise InputError(f"the hall log covers {span} but the video spans {t0:.3f}..{t1:.3f} s "
                         f"on its clock (check time_offset)", file=hall_path)


def run_track(video: str | Path, camera_cfg: CameraConfig, tray_cfg: Any, hall: str | Path,
              time_offset: float, *, centre: str = "refined",
              progress: Callable[[int], None] | None = None,
              debug_video: str | Path | None = None, info: VideoInfo | None = None) -> TrackResult:
    """The whole `track` stage: read the tilt at the frame times, detect, recover theta.

    video : the video file; hall : the tilt log (CSV t, counts | phi, or a track artifact);
    time_offset : hall-log time of frame 0 (s); centre : one of CENTRE_METHODS;
    camera_cfg, tray_cfg : the camera and tray configs; ``progress(1)`` after each frame;
    debug_video : write the frames with the detection drawn there (.mp4);
    info : the video's :func:`probe_video` result if already known.
    """
    from coretray_cli.tray.geometry import TrayGeometry
    from coretray_cli.tray.tilt import read_tilt_log

    if centre not in CENTRE_METHODS:
        raise InputError(f"unknown centre method {centre!r}; use one of {', '.join(CENTRE_METHODS)}",
                         field="centre")
    info = info if info is not None else probe_video(video)
    if not info.fps > 0:
        raise InputError("the video does not state its frame rate", file=video)
    log = read_tilt_log(hall, tray_cfg)
    t_log = np.asarray(log.t, float)
    check_tilt_coverage(t_log, time_offset, time_offset + (info.frame_count - 1) / info.fps, hall)
    camera = PinholeCamera(camera_cfg)
    geometry = TrayGeometry(tray_cfg)
    tilt = log.smooth()
    prior = BallPrior(camera, geometry, lambda t: np.asarray(tilt.phi(np.clip(t, t_log[0], t_log[-1])), float),
                      time_offset, info.fps)
    det = detect_video(video, camera, method=centre, prior=prior, progress=progress,
                       debug_video=debug_video, info=info)
    t = frame_times(det.n_frames, det.fps, time_offset)
    check_tilt_coverage(t_log, t[0], t[-1], hall)
    phi = np.asarray(tilt.phi(t), float)
    return recover_theta(camera, geometry, det, t, phi, centre)
