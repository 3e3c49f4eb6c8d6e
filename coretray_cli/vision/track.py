"""The `track` stage: ball angle theta(t) from a video of the tray and the tilt log.

Per frame (paper Sec. II-B, docs/model.md, camera): colour mask -> largest blob -> centre ray
(:mod:`~coretray_cli.vision.detect`, :mod:`~coretray_cli.vision.cone`, frame after frame by
:mod:`~coretray_cli.vision.search`); then, in one vectorised pass over all frames, the ray
meets the plane of ball centres ``z_tray = h`` tilted by phi(t) (from the hall log at the
frame's time), and the tray point found there gives theta through the tray geometry
(:mod:`~coretray_cli.vision.geometry`). Frames without a plausible ball (none found, wrong
apparent size, off the path) are flagged ``found = False`` with theta NaN; gaps are never
filled.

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
from coretray_cli.vision.geometry import (expected_half_angle, expected_mec_radius,
                                          intersect_centre_plane)
from coretray_cli.vision.search import FrameDetections, detect_video
from coretray_cli.vision.video import VideoInfo, probe_video

#: The ball-centre estimates: the silhouette-cone axis (default) and the paper's minimum
#: enclosing circle.
CENTRE_METHODS = ("refined", "mec")
#: Recovered theta may lie this far outside the tray's limits (rad) before the frame is
#: refused as off the path: a ball resting against a stop, seen with a little tracking
#: error, must stay found; 0.1 rad is 2 cm of travel at R = 0.2 m.
THETA_LIMIT_MARGIN = 0.1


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
    beta_expected = expected_half_angle(pts.distance, R_B)
    if centre == "refined":
        size_ratio = det.half_angle / beta_expected
    else:
        size_ratio = det.radius_mec / expected_mec_radius(camera, rays_cam, beta_expected)
    tol = cfg.detection
    good_size = np.abs(size_ratio - 1.0) <= tol.radius_tolerance
    good_path = residual <= tol.path_tolerance * R_B
    lo, hi = geometry.theta_limits
    in_range = (theta >= lo - THETA_LIMIT_MARGIN) & (theta <= hi + THETA_LIMIT_MARGIN)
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
