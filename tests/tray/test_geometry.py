"""Tray geometry: frames, path, inverse, against docs/model.md (tray; reference values)."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from coretray_cli.config.tray import load_tray
from coretray_cli.tray.geometry import CircularPath, TrayGeometry, TrayPath, rot_x


@pytest.fixture
def geom(repo):
    return TrayGeometry(load_tray(repo / "configs" / "trays" / "hardware.yaml"))


def test_reference_ball_centre_world(geom):
    # docs/model.md, reference values: theta = 0.7, phi = -0.12
    p = geom.ball_center_world([0.7], [-0.12])
    np.testing.assert_allclose(p[0], [0.12884354, 0.35641572, 0.00738580], atol=5e-9)


def test_tray_frame_path_and_sagittal_x(geom):
    th = np.linspace(-1.3, 1.3, 11)
    p = geom.ball_center_tray(th)
    np.testing.assert_allclose(p, np.column_stack([0.2 * np.sin(th), 0.2 * (1 + np.cos(th)),
                                                   np.full(11, 0.05)]), atol=1e-15)
    np.testing.assert_allclose(geom.sagittal_x(th), 0.2 * np.sin(th), atol=1e-15)
    # tilt about x never changes the sagittal coordinate, and preserves distances to the axis
    w = geom.ball_center_world(th, np.linspace(-0.5, 0.5, 11))
    np.testing.assert_allclose(w[:, 0], p[:, 0], atol=1e-15)
    np.testing.assert_allclose(np.hypot(w[:, 1], w[:, 2]), np.hypot(p[:, 1], p[:, 2]), atol=1e-15)


def test_rotation_is_right_handed_about_x():
    # a positive tilt moves the +y axis towards +z
    np.testing.assert_allclose(rot_x([0.3])[0] @ [0, 1, 0], [0, math.cos(0.3), math.sin(0.3)])


def test_inverse_recovers_theta(geom):
    th = np.linspace(-1.39, 1.39, 41)
    np.testing.assert_allclose(geom.theta_from_tray_point(geom.ball_center_tray(th)), th,
                               atol=1e-13)


def test_generic_path_inverse_matches_closed_form():
    class Generic(TrayPath):  # same circle, numeric inverse only
        def point(self, theta):
            return ca.vertcat(0.2 * ca.sin(theta), 0.2 * (1 + ca.cos(theta)))

    th = np.linspace(-1.3, 1.3, 17)
    circle = CircularPath(0.2)
    p, dp = circle.evaluate(th)
    np.testing.assert_allclose(dp, np.column_stack([0.2 * np.cos(th), -0.2 * np.sin(th)]),
                               atol=1e-15)
    # points off the path (0.01 m outwards) project onto the same theta
    n = p - np.array([0.0, 0.2])
    off = p + 0.01 * n / np.linalg.norm(n, axis=1, keepdims=True)
    np.testing.assert_allclose(Generic().theta_from_point(off[:, 0], off[:, 1]), th, atol=1e-10)
    np.testing.assert_allclose(circle.theta_from_point(off[:, 0], off[:, 1]), th, atol=1e-13)


def test_alpha_in_radians(geom):
    np.testing.assert_allclose(geom.alpha([-1.0, 0.0, 1.0]), math.radians(30), atol=1e-15)
