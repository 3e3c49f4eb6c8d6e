"""Tray geometry: the path of the ball centre, frames and alpha(theta).

Frames (docs/model.md, tray): world x forward (sagittal), y lateral, z up; the tray
frame is the world frame rotated by ``Rx(phi)`` about the tilt axis x. The ball
centre moves in the plane ``z_tray = h`` along a path ``p(theta)``.

A path is any :class:`TrayPath`: it gives the in-plane point ``(x, y)(theta)``
as a casadi expression (its derivative comes from automatic differentiation)
and, optionally, an analytic inverse. :class:`CircularPath` is the paper's tray,
``p(theta) = (R sin theta, R (1 + cos theta), h)``.
"""

from __future__ import annotations

import abc
import functools
from typing import Any

import casadi as ca
import numpy as np

from coretray_cli.tray.alpha import AlphaProfile, alpha_profile


class TrayPath(abc.ABC):
    """A path of the ball centre in the tray plane, parametrised by theta (rad).

    Subclasses implement :meth:`point` (casadi SX in, 2-vector ``(x, y)`` in m
    out, tray frame). :meth:`theta_from_point` has a generic numeric inverse
    (nearest point on the path over ``search_range``); override it when the
    path has a closed form.
    """

    #: theta interval (rad) the generic inverse searches.
    search_range: tuple[float, float] = (-np.pi, np.pi)

    @abc.abstractmethod
    def point(self, theta: Any) -> Any:
        """In-plane position ``(x, y)`` (m) of the ball centre at theta, as casadi SX."""

    @functools.cached_property
    def _function(self) -> ca.Function:
        th = ca.SX.sym("theta")
        xy = self.point(th)
        return ca.Function("p", [th], [xy, ca.jacobian(xy, th)])

    def evaluate(self, theta: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(p, dp/dtheta)`` as ``(N, 2)`` arrays (m, m/rad) for an array of theta."""
        theta = np.atleast_1d(np.asarray(theta, dtype=float)).ravel()
        p, dp = self._function.map(theta.size)(theta[None, :])
        return np.asarray(p).T, np.asarray(dp).T

    def theta_from_point(self, x: Any, y: Any) -> np.ndarray:
        """theta (rad) of the path point nearest to tray-plane points ``(x, y)`` (m)."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        y = np.atleast_1d(np.asarray(y, dtype=float))
        grid = np.linspace(*self.search_range, 4097)
        pg, _ = self.evaluate(grid)
        d2 = (x[:, None] - pg[None, :, 0]) ** 2 + (y[:, None] - pg[None, :, 1]) ** 2
        theta = grid[np.argmin(d2, axis=1)]
        for _ in range(4):  # Gauss-Newton on (p(theta) - P) . p'(theta) = 0
            p, dp = self.evaluate(theta)
            rx, ry = p[:, 0] - x, p[:, 1] - y
            theta = theta - (rx * dp[:, 0] + ry * dp[:, 1]) / (dp[:, 0] ** 2 + dp[:, 1] ** 2)
        return theta


class CircularPath(TrayPath):
    """The paper's circular tray: ``(x, y) = (R sin theta, R (1 + cos theta))``.

    theta = 0 is the point farthest from the tilt axis; R in m.
    """

    def __init__(self, R: float):
        self.R = float(R)

    def point(self, theta: Any) -> Any:
        return ca.vertcat(self.R * ca.sin(theta), self.R * (1 + ca.cos(theta)))

    def evaluate(self, theta: Any) -> tuple[np.ndarray, np.ndarray]:
        theta = np.atleast_1d(np.asarray(theta, dtype=float)).ravel()
        s, c = np.sin(theta), np.cos(theta)
        return (np.column_stack([self.R * s, self.R * (1 + c)]),
                np.column_stack([self.R * c, -self.R * s]))

    def theta_from_point(self, x: Any, y: Any) -> np.ndarray:
        """``theta = atan2(x, y - R)`` (rad)."""
        return np.arctan2(np.asarray(x, dtype=float), np.asarray(y, dtype=float) - self.R)


def rot_x(phi: Any) -> np.ndarray:
    """Rotation matrices ``Rx(phi)``, shape ``(N, 3, 3)`` for an array of phi (rad)."""
    phi = np.atleast_1d(np.asarray(phi, dtype=float))
    c, s = np.cos(phi), np.sin(phi)
    out = np.zeros(phi.shape + (3, 3))
    out[..., 0, 0] = 1.0
    out[..., 1, 1], out[..., 1, 2] = c, -s
    out[..., 2, 1], out[..., 2, 2] = s, c
    return out


class TrayGeometry:
    """Geometry of one tray design.

    Parameters
    ----------
    cfg : a :class:`~coretray_cli.config.tray.TrayConfig`.
    path : the path of ball centres; default the config's circular path of radius R.
    """

    def __init__(self, cfg: Any, path: TrayPath | None = None):
        self.cfg = cfg
        self.h = float(cfg.tray.h)
        self.path: TrayPath = path if path is not None else CircularPath(cfg.tray.R)
        self.alpha_profile: AlphaProfile = alpha_profile(cfg.tray.alpha)
        self.theta_limits = cfg.tray.theta_limits

    def alpha(self, theta: Any) -> np.ndarray:
        """Rail contact half-angle alpha(theta) (rad)."""
        return self.alpha_profile.numpy(np.asarray(theta, dtype=float))

    def ball_center_tray(self, theta: Any) -> np.ndarray:
        """Ball centre in the tray frame, ``(N, 3)`` (m), at theta (rad)."""
        p, _ = self.path.evaluate(theta)
        return np.column_stack([p, np.full(len(p), self.h)])

    def ball_center_world(self, theta: Any, phi: Any) -> np.ndarray:
        """Ball centre in the world frame ``Rx(phi) p(theta)``, ``(N, 3)`` (m)."""
        p = self.ball_center_tray(theta)
        rot = rot_x(np.broadcast_to(np.asarray(phi, dtype=float), (len(p),)))
        return np.einsum("nij,nj->ni", rot, p)

    def theta_from_tray_point(self, p: Any) -> np.ndarray:
        """theta (rad) of tray-frame points ``p`` ``(N, 2 or 3)`` (m) on the plane of centres."""
        p = np.atleast_2d(np.asarray(p, dtype=float))
        return self.path.theta_from_point(p[:, 0], p[:, 1])

    def sagittal_x(self, theta: Any) -> np.ndarray:
        """Sagittal (world x) coordinate of the ball centre (m) at theta (rad); independent
        of phi."""
        return self.ball_center_tray(theta)[:, 0]
