"""From a ray through the ball's centre to a point of the tilted tray (docs/model.md, camera).

The ray meets the plane of ball centres ``z_tray = h``, tilted by phi at the frame's time;
the tray point found there gives theta through the tray geometry. The apparent size the
ball should have at that distance is the plausibility check of a detection.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coretray_cli.vision.camera import PinholeCamera

#: A ray meeting the plane of centres at a cosine below this (1) is taken as parallel to it.
PARALLEL_COSINE = 1e-9


@dataclass
class PlanePoints:
    """Ray / plane-of-centres intersections for N frames."""

    world: np.ndarray          # (N,3) m
    tray: np.ndarray           # (N,3) m, tray frame (z = h)
    distance: np.ndarray       # (N,) camera centre to the point, m


def intersect_centre_plane(camera: PinholeCamera, rays_world: np.ndarray, phi: np.ndarray,
                           h: float) -> PlanePoints:
    """Meet each world ray ``rays_world`` (N,3) from ``camera``'s centre with the plane
    ``z_tray = h`` (m) of the tray tilted by phi (N,, rad).

    The plane's world normal is ``Rx(phi) e_z``; rays parallel to it or meeting it behind
    the camera give NaN.
    """
    d = np.atleast_2d(rays_world)
    phi = np.asarray(phi, dtype=float)
    n = np.stack([np.zeros_like(phi), -np.sin(phi), np.cos(phi)], axis=1)
    denom = np.einsum("ij,ij->i", n, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (h - n @ camera.t) / denom
    s = np.where((np.abs(denom) > PARALLEL_COSINE) & (s > 0), s, np.nan)
    world = camera.t + s[:, None] * d
    c, sn = np.cos(phi), np.sin(phi)
    tray = np.stack([world[:, 0], c * world[:, 1] + sn * world[:, 2],
                     -sn * world[:, 1] + c * world[:, 2]], axis=1)       # Rx(phi)^T world
    return PlanePoints(world, tray, s)


def expected_mec_radius(camera: PinholeCamera, rays_camera: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """Semi-major axis (px) of the image of a sphere of half-angle beta (rad) seen along
    rays_camera (N,3) by ``camera`` (at its mean focal length).

    A sphere off the optical axis by gamma images (undistorted) as an ellipse spanning
    ``tan(gamma - beta) .. tan(gamma + beta)`` radially; its minimum enclosing circle has
    that half-span as radius.
    """
    f = 0.5 * (camera.cfg.fx + camera.cfg.fy)
    gamma = np.arccos(np.clip(rays_camera[:, 2], -1.0, 1.0))
    return 0.5 * f * (np.tan(gamma + beta) - np.tan(gamma - beta))


def expected_half_angle(distance: np.ndarray, ball_radius: float) -> np.ndarray:
    """Half-angle beta (rad) of the silhouette cone of a ball of radius ``ball_radius`` R_B (m)
    at ``distance`` (m)."""
    return np.arcsin(np.clip(ball_radius / distance, 0.0, 1.0))


def outline_radius(camera: PinholeCamera, rays_camera: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """Mean semi-axis (px) of the image of a sphere of half-angle beta (rad) seen along
    rays_camera (N,3) by ``camera`` (f its mean focal length): off the optical axis by gamma
    it is an ellipse with semi-axes
    ``f sin(b) / sqrt(cos^2 g - sin^2 b)`` and ``f sin(b) cos(b) / (cos^2 g - sin^2 b)``."""
    f = 0.5 * (camera.cfg.fx + camera.cfg.fy)
    c2 = np.clip(rays_camera[:, 2], -1.0, 1.0) ** 2
    sb = np.sin(beta)
    q = np.maximum(c2 - sb * sb, 1e-9)
    return 0.5 * f * (sb / np.sqrt(q) + sb * np.cos(beta) / q)


class BallPrior:
    """The radius (px) the ball's outline would have at a pixel in frame k: the pixel's ray
    meets the plane of ball centres (the tray tilted by phi at the frame's time), and the
    ball of radius R_B there has a known apparent size.

    camera : the camera; geometry : the :class:`~coretray_cli.tray.geometry.TrayGeometry`
    (h, R_B); phi_of_time : hall-clock time (s) -> phi (rad); frame k is at
    time_offset + k / fps.
    """

    def __init__(self, camera: PinholeCamera, geometry, phi_of_time, time_offset: float, fps: float):
        self.camera, self.geometry = camera, geometry
        self.R_B = float(geometry.cfg.ball.radius)
        self._phi_of_time = phi_of_time
        self.time_offset, self.fps = float(time_offset), float(fps)
        self._phi: np.ndarray = np.zeros(0)

    def phi(self, k: int) -> float:
        """phi (rad) at frame k, evaluated in blocks of 256 frames."""
        if k >= len(self._phi):
            n = (k // 256 + 1) * 256
            self._phi = np.asarray(self._phi_of_time(self.time_offset + np.arange(n) / self.fps), float)
        return float(self._phi[k])

    def __call__(self, centre: np.ndarray, k: int) -> float:
        """Expected outline radius (px) for a ball centre imaged at ``centre`` (px) in frame k."""
        ray = self.camera.rays_camera(np.asarray(centre, float)[None])
        pts = intersect_centre_plane(self.camera, ray @ self.camera.R.T, np.array([self.phi(k)]), self.geometry.h)
        beta = expected_half_angle(pts.distance, self.R_B)
        return float(outline_radius(self.camera, ray, beta)[0])
