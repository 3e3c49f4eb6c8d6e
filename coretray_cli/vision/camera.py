"""Pinhole camera with OpenCV lens distortion: projection, undistortion and viewing rays.

Pixel convention: OpenCV's, the centre of the top-left pixel is (0, 0); u right, v down.
Rays are unit vectors in the world frame of docs/model.md (x forward, z up) starting at the
camera's optical centre.
"""

from __future__ import annotations

import numpy as np
import cv2

from coretray_cli.config.camera import CameraConfig

_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-12)


class PinholeCamera:
    """The camera of a :class:`CameraConfig` ``cfg``: intrinsics K, distortion D, pose (R, t)."""

    def __init__(self, cfg: CameraConfig):
        self.cfg = cfg
        self.K = cfg.K
        self.D = cfg.distortion.coefficients()
        self.distorted = not cfg.distortion.is_zero
        U, _, Vt = np.linalg.svd(cfg.rotation)
        self.R = U @ Vt                     # world_from_camera rotation, re-orthonormalised
        self.t = cfg.position               # optical centre, world (m)
        self.width, self.height = cfg.width, cfg.height
        self._grid: np.ndarray | None = None

    # -- camera <-> world -----------------------------------------------------------------
    def to_camera(self, points_world: np.ndarray) -> np.ndarray:
        """World points ``points_world`` (N,3, m) in camera coordinates (N,3, m; z = depth
        along the axis)."""
        p = np.atleast_2d(np.asarray(points_world, dtype=float))
        return (p - self.t) @ self.R

    # -- projection -----------------------------------------------------------------------
    def project(self, points_world: np.ndarray) -> np.ndarray:
        """Pixels (N,2, px) of world points ``points_world`` (N,3, m), lens distortion applied.

        Points behind the camera give NaN.
        """
        pc = self.to_camera(points_world)
        out = np.full((len(pc), 2), np.nan)
        front = pc[:, 2] > 1e-9
        if np.any(front):
            xn = pc[front, :2] / pc[front, 2:3]
            out[front] = self.distort_normalized(xn) * [self.cfg.fx, self.cfg.fy] + [self.cfg.cx, self.cfg.cy]
        return out

    def distort_normalized(self, xn: np.ndarray) -> np.ndarray:
        """Apply the Brown–Conrady model (OpenCV k1, k2, p1, p2, k3) to normalised coords
        ``xn`` (N,2)."""
        xn = np.asarray(xn, dtype=float)
        if not self.distorted:
            return xn
        k1, k2, p1, p2, k3 = self.D
        x, y = xn[:, 0], xn[:, 1]
        r2 = x * x + y * y
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        return np.stack([xd, yd], axis=1)

    # -- back-projection ------------------------------------------------------------------
    def normalized(self, pixels: np.ndarray) -> np.ndarray:
        """Undistorted normalised image coordinates (N,2) of pixels (N,2, px)."""
        px = np.atleast_2d(np.asarray(pixels, dtype=np.float64))
        if not self.distorted:
            return (px - [self.cfg.cx, self.cfg.cy]) / [self.cfg.fx, self.cfg.fy]
        src = px.reshape(-1, 1, 2)
        if hasattr(cv2, "undistortPointsIter"):          # OpenCV 4
            und = cv2.undistortPointsIter(src, self.K, self.D, None, None, _UNDISTORT_CRITERIA)
        else:                                            # OpenCV 5: criteria is an argument
            und = cv2.undistortPoints(src, self.K, self.D, criteria=_UNDISTORT_CRITERIA)
        return und.reshape(-1, 2)

    def rays_camera(self, pixels: np.ndarray) -> np.ndarray:
        """Unit viewing directions (N,3) in camera coordinates of pixels (N,2, px)."""
        xn = self.normalized(pixels)
        d = np.empty((len(xn), 3))
        d[:, :2] = xn
        d[:, 2] = 1.0
        d *= (1.0 / np.sqrt(np.einsum("ij,ij->i", d, d)))[:, None]
        return d

    def rays(self, pixels: np.ndarray) -> np.ndarray:
        """Unit viewing directions (N,3) in the world frame of pixels (N,2, px)."""
        return self.rays_camera(pixels) @ self.R.T

    def pixel_rays(self) -> np.ndarray:
        """World ray of every pixel centre, (height, width, 3), computed once and cached."""
        if self._grid is None:
            v, u = np.mgrid[0:self.height, 0:self.width]
            px = np.stack([u.ravel(), v.ravel()], axis=1).astype(float)
            self._grid = self.rays(px).reshape(self.height, self.width, 3)
        return self._grid

    # -- sphere silhouettes ---------------------------------------------------------------
    def sphere_angular_radius(self, centres_world: np.ndarray, radius: float) -> np.ndarray:
        """Half-angle (rad) of the cone of rays tangent to a sphere of ``radius`` (m) at each
        centre of ``centres_world`` (N,3, m)."""
        d = np.linalg.norm(np.atleast_2d(centres_world) - self.t, axis=1)
        return np.arcsin(np.clip(radius / d, 0.0, 1.0))

    def sphere_image_radius(self, centres_world: np.ndarray, radius: float) -> np.ndarray:
        """Approximate image radius (px) of a sphere of ``radius`` (m) at each centre of
        ``centres_world`` (N,3, m): the cone's half-angle at the mean focal length.

        Exact at the image centre; off-axis the silhouette is an ellipse that is larger
        along the radial direction.
        """
        f = 0.5 * (self.cfg.fx + self.cfg.fy)
        return f * np.tan(self.sphere_angular_radius(centres_world, radius))
