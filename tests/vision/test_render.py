"""The synthetic camera picture: the sphere's exact silhouette, noise and motion blur."""

import numpy as np
import pytest

from coretray_cli.vision.camera import PinholeCamera
from coretray_cli.vision.render import Renderer, RenderOptions, TrayScene


def _renderer(cam_cfg, geometry, **opts):
    return Renderer(PinholeCamera(cam_cfg), TrayScene.from_geometry(geometry), RenderOptions(**opts))


@pytest.mark.parametrize("theta, phi", [(0.0, 0.0), (1.2, -0.2), (-1.3, 0.25)])
def test_ball_coverage_is_the_ellipse_of_a_sphere(kinect, geometry, theta, phi, ball_at):
    """Off axis by gamma, a sphere of half-angle beta images as an ellipse with semi-axes
    a = f sin(b) cos(b) / (cos^2 g - sin^2 b) and b = f sin(b) / sqrt(cos^2 g - sin^2 b)."""
    r = _renderer(kinect, geometry)
    cam = r.camera
    c = ball_at(theta, phi)[0]
    cover, _ = r.ball_layer(c, (0, 0, 640, 480))
    dist = np.linalg.norm(c - cam.t)
    beta = np.arcsin(geometry.cfg.ball.radius / dist)
    gamma = np.arccos(cam.to_camera(c[None])[0, 2] / dist)
    q = np.cos(gamma) ** 2 - np.sin(beta) ** 2
    area = np.pi * 525 ** 2 * np.sin(beta) ** 2 * np.cos(beta) / q ** 1.5
    assert cover.sum() == pytest.approx(area, rel=2e-3)
    # the coverage-weighted centroid is the ellipse centre, off the projected centre radially
    v, u = np.mgrid[0:480, 0:640]
    centroid = np.array([(u * cover).sum(), (v * cover).sum()]) / cover.sum()
    centre_px = cam.project(c[None])[0]
    radial = centre_px - [319.5, 239.5]
    shift = 525 * (0.5 * (np.tan(gamma + beta) + np.tan(gamma - beta)) - np.tan(gamma))
    expected = centre_px + (shift * radial / np.linalg.norm(radial) if gamma > 1e-6 else 0)
    assert np.linalg.norm(centroid - expected) < 0.02


def test_noise_level_and_determinism(kinect, geometry, ball_at):
    c = ball_at(0.4, -0.1)[0]
    clean = _renderer(kinect, geometry, noise=0.0).render(c, -0.1).astype(float)
    noisy = _renderer(kinect, geometry, noise=4.0).render(c, -0.1, np.random.default_rng(5)).astype(float)
    again = _renderer(kinect, geometry, noise=4.0).render(c, -0.1, np.random.default_rng(5))
    assert np.std(noisy - clean) == pytest.approx(4.0, rel=0.05)
    assert np.array_equal(noisy.astype(np.uint8), again)


def test_motion_blur_spreads_the_ball_along_its_motion(kinect, geometry, ball_at):
    r = _renderer(kinect, geometry, noise=0.0, optical_blur=0.0)
    theta = np.linspace(-0.1, 0.1, 9)
    sub = ball_at(theta, np.full(9, -0.1))
    box = (0, 0, 640, 480)
    sharp, _ = r.ball_layer(sub[4], box)
    covers = [r.ball_layer(c, box)[0] for c in sub]
    blurred = np.mean(covers, axis=0)
    cols_sharp = np.flatnonzero(sharp.max(axis=0) > 0.5)
    cols_blur = np.flatnonzero(blurred.max(axis=0) > 0.05)
    travel = np.ptp(r.camera.project(sub)[:, 0])
    assert (cols_blur.size - cols_sharp.size) == pytest.approx(travel, abs=3)
    img = r.render(sub, -0.1)
    assert img.shape == (480, 640, 3) and img.dtype == np.uint8


def test_distorted_camera_renders_ball_at_its_projection(geometry, distorted, ball_at):
    cfg = distorted
    r = _renderer(cfg, geometry, noise=0.0)
    c = ball_at(-1.2, 0.15)[0]
    cover, _ = r.ball_layer(c, (0, 0, 640, 480))
    px = r.camera.project(c[None])[0]
    v, u = np.mgrid[0:480, 0:640]
    centroid = np.array([(u * cover).sum(), (v * cover).sum()]) / cover.sum()
    assert np.linalg.norm(centroid - px) < 2.0         # within the perspective/distortion shift
    assert cover[int(round(px[1])), int(round(px[0]))] == 1.0
