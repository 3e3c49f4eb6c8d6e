"""The ball of known radius fitted to its outline's rays: on the plane of centres, or on its path.

The rays r_i through the outline of a sphere of radius R_B centred at P make the angle
``beta = asin(R_B / |P - o|)`` with the ray through P (o: the camera centre). When the
sphere's size is known and its centre lies on the plane of ball centres ``z_tray = h``
tilted by phi, the ray d through the centre fixes P (where d meets the plane) and with it
beta: the outline has two unknowns, the direction d (:func:`fit_on_plane`). On the path
``P = Rx(phi) p(theta)`` it has one, theta (:func:`fit_on_path`). Both minimise the angular
distances ``angle(r_i, d) - beta`` of the outline points, in px at the focal length, by
Gauss–Newton, all frames at once (frames x rays arrays, NaN where a ray has no point),
dropping points farther than a few robust deviations. With a part of the outline hidden, a
free cone (three unknowns, :mod:`~coretray_cli.vision.cone`) trades its size against its
position along the hidden direction; these fits cannot.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from coretray_cli.vision.camera import PinholeCamera

#: Gauss-Newton iterations between two robust reweightings (1), and reweightings (1).
GN_ITERATIONS = 4
REWEIGHTINGS = 3
#: Inliers lie within this many robust deviations of the fitted outline (1)...
OUTLIER_SIGMAS = 3.0
#: ... or within this (px): the edge points scatter by ~0.3 px.
OUTLIER_FLOOR_PX = 1.0
#: Median absolute deviation -> standard deviation of a normal distribution (1).
MAD_TO_SIGMA = 1.4826
#: Finite-difference step of the numerical derivatives (rad of direction, rad of theta).
FD_STEP = 1e-6


@dataclass
class SphereFit:
    """Known-size sphere fits of N frames.

    axis : (N,3) unit ray through the centre, camera frame (NaN where no fit).
    centre_world : (N,3) the centre, m, world frame.
    inliers : (N,M) the outline points kept.
    rms_px : (N,) rms angular residual of the inliers, px at the focal length.
    theta : (N,) path parameter (rad) for :func:`fit_on_path`, NaN for :func:`fit_on_plane`.
    """

    axis: np.ndarray
    centre_world: np.ndarray
    inliers: np.ndarray
    rms_px: np.ndarray
    theta: np.ndarray


def _angles(rays: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Angles (rad) between rays (N,M,3) and each frame's axis (N,3)."""
    dot = np.einsum("nmi,ni->nm", rays, axis)
    cross = np.linalg.norm(np.cross(rays, axis[:, None, :]), axis=2)
    return np.arctan2(cross, dot)


def _tangent_basis(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (N,3) perpendicular to each unit d (N,3) and to each other."""
    helper = np.where(np.abs(d[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    e1 = np.cross(d, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    return e1, np.cross(d, e1)


def _robust_mask(res: np.ndarray, finite: np.ndarray) -> np.ndarray:
    """Points (N,M) within max(OUTLIER_FLOOR_PX, OUTLIER_SIGMAS x robust deviation) of 0."""
    a = np.where(finite, np.abs(res), np.nan)
    with np.errstate(invalid="ignore"):
        med = np.nanmedian(np.where(finite.any(axis=1)[:, None], a, 0.0), axis=1)
        tol = np.maximum(OUTLIER_FLOOR_PX, OUTLIER_SIGMAS * MAD_TO_SIGMA * med)
        return finite & (a <= tol[:, None])


def _plane_centres(camera: PinholeCamera, d_cam: np.ndarray, phi: np.ndarray, h: float):
    """Where the rays d_cam (N,3, camera frame) meet the plane z_tray = h tilted by phi (N,):
    (centres (N,3) world m, distances (N,) m); NaN behind the camera or parallel."""
    d = d_cam @ camera.R.T
    n = np.stack([np.zeros_like(phi), -np.sin(phi), np.cos(phi)], axis=1)
    denom = np.einsum("ij,ij->i", n, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (h - n @ camera.t) / denom
    s = np.where((np.abs(denom) > 1e-9) & (s > 0), s, np.nan)
    return camera.t + s[:, None] * d, s


def fit_on_plane(camera: PinholeCamera, rays: np.ndarray, phi: np.ndarray, h: float,
                 ball_radius: float, axis0: np.ndarray, use: np.ndarray | None = None,
                 weights: np.ndarray | None = None) -> SphereFit:
    """The sphere of radius ``ball_radius`` R_B (m) centred on the plane of centres (h m,
    tilted by phi (N,) rad) whose outline best fits the rays (N,M,3, camera frame, NaN where
    none), starting from the axes axis0 (N,3) and the points ``use`` (N,M; default all
    finite), each point weighted by ``weights`` (N,M; default 1)."""
    f = 0.5 * (camera.cfg.fx + camera.cfg.fy)
    finite = np.isfinite(rays[..., 0])
    rays = np.where(finite[..., None], rays, 0.0)
    use = finite.copy() if use is None else (use & finite)
    wt = np.ones(finite.shape) if weights is None else np.where(finite, weights, 0.0)
    d = axis0 / np.linalg.norm(axis0, axis=1, keepdims=True)

    def residual(dd: np.ndarray) -> np.ndarray:
        _, dist = _plane_centres(camera, dd, phi, h)
        beta = np.arcsin(np.clip(ball_radius / dist, 0.0, 1.0))
        return f * (_angles(rays, dd) - beta[:, None])

    for _ in range(REWEIGHTINGS):
        for _ in range(GN_ITERATIONS):
            e1, e2 = _tangent_basis(d)
            r0 = residual(d)
            J = np.stack([(residual(d + FD_STEP * e) - r0) / FD_STEP for e in (e1, e2)], axis=2)
            w = use & np.isfinite(r0)
            J = np.where(w[..., None], J, 0.0)
            r0 = np.where(w, r0, 0.0)
            A = np.einsum("nmi,nm,nmj->nij", J, wt, J)
            b = np.einsum("nmi,nm,nm->ni", J, wt, r0)
            det = A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] ** 2
            ok = (w.sum(axis=1) >= 3) & (np.abs(det) > 1e-12)
            det = np.where(ok, det, 1.0)
            da = np.where(ok, -(A[:, 1, 1] * b[:, 0] - A[:, 0, 1] * b[:, 1]) / det, 0.0)
            db = np.where(ok, -(A[:, 0, 0] * b[:, 1] - A[:, 0, 1] * b[:, 0]) / det, 0.0)
            d = d + da[:, None] * e1 + db[:, None] * e2
            d /= np.linalg.norm(d, axis=1, keepdims=True)
        res = residual(d)
        use = _robust_mask(res, finite & np.isfinite(res))
    res = residual(d)
    centres, _ = _plane_centres(camera, d, phi, h)
    n_use = use.sum(axis=1)
    rms = np.sqrt(np.where(use, res ** 2, 0.0).sum(axis=1) / np.maximum(n_use, 1))
    bad = n_use < 3
    d[bad], centres[bad], rms[bad] = np.nan, np.nan, np.nan
    return SphereFit(d, centres, use, rms, np.full(len(d), np.nan))


def fit_on_path(camera: PinholeCamera, geometry: Any, rays: np.ndarray, phi: np.ndarray,
                theta0: np.ndarray, use: np.ndarray | None = None,
                weights: np.ndarray | None = None) -> SphereFit:
    """The ball (radius R_B of the tray config of ``geometry``, a
    :class:`~coretray_cli.tray.geometry.TrayGeometry`) on its path ``Rx(phi) p(theta)``
    whose outline best fits the rays (N,M,3, camera frame, NaN where none): theta (N,) rad
    from theta0, fitted to the points ``use`` (N,M; default all finite) weighted by
    ``weights``."""
    f = 0.5 * (camera.cfg.fx + camera.cfg.fy)
    R_B = float(geometry.cfg.ball.radius)
    finite = np.isfinite(rays[..., 0])
    rays = np.where(finite[..., None], rays, 0.0)
    use = finite.copy() if use is None else (use & finite)
    wt = np.ones(finite.shape) if weights is None else np.where(finite, weights, 0.0)
    theta = np.where(np.isfinite(theta0), theta0, 0.0).astype(float)

    def residual(th: np.ndarray) -> np.ndarray:
        X = camera.to_camera(geometry.ball_center_world(th, phi))
        dist = np.linalg.norm(X, axis=1)
        beta = np.arcsin(np.clip(R_B / dist, 0.0, 1.0))
        return f * (_angles(rays, X / dist[:, None]) - beta[:, None])

    for _ in range(REWEIGHTINGS):
        for _ in range(GN_ITERATIONS):
            r0 = residual(theta)
            J = (residual(theta + FD_STEP) - r0) / FD_STEP
            w = use & np.isfinite(r0)
            jj = np.where(w, wt * J * J, 0.0).sum(axis=1)
            jr = np.where(w, wt * J * r0, 0.0).sum(axis=1)
            ok = (w.sum(axis=1) >= 2) & (jj > 1e-12)
            theta = theta - np.where(ok, jr / np.where(ok, jj, 1.0), 0.0)
        res = residual(theta)
        use = _robust_mask(res, finite & np.isfinite(res))
    res = residual(theta)
    centres = geometry.ball_center_world(theta, phi)
    X = camera.to_camera(centres)
    axis = X / np.linalg.norm(X, axis=1, keepdims=True)
    n_use = use.sum(axis=1)
    rms = np.sqrt(np.where(use, res ** 2, 0.0).sum(axis=1) / np.maximum(n_use, 1))
    bad = (n_use < 2) | ~np.isfinite(theta0)
    theta[bad], axis[bad], centres[bad], rms[bad] = np.nan, np.nan, np.nan, np.nan
    return SphereFit(axis, centres, use, rms, theta)
