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
    """Meet each world ray (N,3) with the plane ``z_tray = h`` (m) of the tray tilted by phi (N,, rad).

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
    rays_camera (N,3).

    A sphere off the optical axis by gamma images (undistorted) as an ellipse spanning
    ``tan(gamma - beta) .. tan(gamma + beta)`` radially; its minimum enclosing circle has
    that half-span as radius.
    """
    f = 0.5 * (camera.cfg.fx + camera.cfg.fy)
    gamma = np.arccos(np.clip(rays_camera[:, 2], -1.0, 1.0))
    return 0.5 * f * (np.tan(gamma + beta) - np.tan(gamma - beta))


def expected_half_angle(distance: np.ndarray, ball_radius: float) -> np.ndarray:
    """Half-angle beta (rad) of the silhouette cone of a ball of radius R_B (m) at ``distance`` (m)."""
    return np.arcsin(np.clip(ball_radius / distance, 0.0, 1.0))
