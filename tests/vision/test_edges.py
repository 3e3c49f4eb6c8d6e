"""The outline's edge points on rendered frames of known truth, and the fits to them."""

import cv2
import numpy as np
import pytest

from coretray_cli.config.camera import BallColour
from coretray_cli.config.footage import FootageSettings
from coretray_cli.vision.camera import PinholeCamera
from coretray_cli.vision.edges import EdgeFinder, chroma_weights, fit_circle, fit_circle_known_radius, fit_outline
from coretray_cli.vision.footage import FootageRenderer, LensRays
from coretray_cli.vision.render import TrayScene
from coretray_cli.vision.sphere_fit import fit_on_path, fit_on_plane


def _true_outline(cam, centre, R_B, n=3600):
    oc = centre - cam.t
    D = np.linalg.norm(oc)
    e1 = np.cross(oc / D, [0.0, 0.0, 1.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(oc / D, e1)
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rho, mid = R_B * np.sqrt(1 - (R_B / D) ** 2), cam.t + oc * (1 - (R_B / D) ** 2)
    return cam.project(mid + rho * (np.cos(a)[:, None] * e1 + np.sin(a)[:, None] * e2))


def test_chroma_direction_ignores_grey():
    w = chroma_weights(BallColour())
    assert abs(w.sum()) < 1e-12 and w[2] > 0.5 and w[0] < -0.5       # orange: R up, B down


def test_lens_inversion_matches_opencv(distorted):
    cam = PinholeCamera(distorted)
    lens = LensRays(cam)
    v, u = np.mgrid[0:480:29, 0:640:37]
    px = np.column_stack([u.ravel(), v.ravel()]).astype(float)
    assert np.abs(lens.xn[v.ravel(), u.ravel()] - cam.normalized(px)).max() < 1e-6


def test_edges_lie_on_the_true_outline_under_a_side_light(distorted, geometry, ball_at):
    """Rays from a centre 2 px off the truth: the points found lie on the projected outline
    of the sphere within 0.3 px (median), the lit and the dark side alike."""
    cam = PinholeCamera(distorted)
    r = FootageRenderer(cam, TrayScene.from_geometry(geometry), FootageSettings(samples=9), 4.0, 0.7)
    finder = EdgeFinder(BallColour(), "srgb")
    rng = np.random.default_rng(3)
    errs = []
    for theta in (-0.9, -0.2, 0.5, 1.1):
        c = ball_at(theta, -0.15)
        frame = r.render(c, -0.15, np.zeros(1), rng)
        px = cam.project(c)[0]
        fit = fit_outline(finder, frame, px + [2.0, -1.0], cam.sphere_image_radius(c, 0.05715)[0], 3.0)
        assert fit is not None and fit.coverage >= 0.6
        out = _true_outline(cam, c[0], 0.05715)
        d = np.min(np.linalg.norm(fit.points[:, None, :] - out[None], axis=2), axis=1)
        errs.append(d)
    errs = np.concatenate(errs)
    assert np.median(errs) < 0.3 and np.percentile(errs, 90) < 0.8


def _shaded_ball_frame():
    """A 200 px frame (linear response): an orange disk of radius 40 px at (100.3, 99.6), lit
    evenly on its left half; on its right half the chroma falls towards the limb by 3 DN/px
    to 4 DN there (a dark limb merged with its shading); a dark sleeve over y > 130 px."""
    w = chroma_weights(BallColour())
    y, x = np.mgrid[0:200, 0:200].astype(float)
    r = np.hypot(x - 100.3, y - 99.6)
    c = np.where(x < 100.3, 120.0, np.clip(4.0 + 3.0 * (40.0 - r), 0.0, 120.0)) * (r < 40.0)
    c[y > 130] = 0.0
    img = cv2.GaussianBlur(128.0 + c[..., None] * w[None, None, :], (0, 0), 0.8)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def test_a_dark_limb_is_seen_unsharp_and_a_sleeve_not_at_all():
    """Rays whose fall at the outline is too wide to locate are marked unsharp (seen, no point);
    rays under the sleeve find neither a point nor an unsharp fall; the lit half gives points."""
    finder = EdgeFinder(BallColour(), "linear")
    fit = fit_outline(finder, _shaded_ball_frame(), np.array([101.0, 99.0]), 40.0, 2.5)
    e = fit.edges
    d = finder.directions
    hidden = 99.6 + 38.0 * d[:, 1] > 130.0            # the ray meets the sleeve before the limb
    lit = (d[:, 0] < -0.2) & ~hidden
    dark = (d[:, 0] > 0.2) & ~hidden
    has_point = np.isfinite(e.points[:, 0])
    assert not (e.unsharp & has_point).any()
    assert not (e.unsharp[hidden] | has_point[hidden]).any()
    assert has_point[lit].all() and not e.unsharp[lit].any()
    assert e.unsharp[dark].sum() >= 4
    pts = e.points[lit]
    assert np.abs(np.hypot(pts[:, 0] - 100.3, pts[:, 1] - 99.6) - 40.0).max() < 0.3


def test_circle_fits():
    rng = np.random.default_rng(0)
    a = rng.uniform(0, 1.4 * np.pi, 50)                       # a 250 deg arc
    pts = np.column_stack([100 + 40 * np.cos(a), 80 + 40 * np.sin(a)]) + rng.normal(0, 0.2, (50, 2))
    pts[:8] += 5.0                                            # outliers
    c = fit_circle(pts)
    assert np.allclose(c.centre, [100, 80], atol=0.15) and abs(c.radius - 40) < 0.15
    assert not c.inliers[:8].any() and c.inliers[8:].all()
    k = fit_circle_known_radius(pts[8:], 40.0, np.array([97.0, 83.0]))
    assert np.allclose(k.centre, [100, 80], atol=0.1)


def test_sphere_fits_recover_the_ball_from_half_its_outline(kinect, geometry, ball_at):
    """Outline rays of balls on the path, half of each outline cut away: the ball of known
    radius on the plane (two unknowns) and on the path (one) find it to 1e-6."""
    cam = PinholeCamera(kinect)
    theta = np.array([-1.0, 0.2, 0.9])
    phi = np.array([-0.1, -0.2, -0.05])
    rays = []
    for th, p in zip(theta, phi):
        c = ball_at(th, p)[0]
        out = _true_outline(cam, c, 0.05715, 64)
        r = cam.rays_camera(out)
        r[32:] = np.nan
        rays.append(r)
    rays = np.array(rays)
    X = cam.to_camera(ball_at(theta, phi))
    axis = X / np.linalg.norm(X, axis=1, keepdims=True)
    start = axis + [0.01, -0.01, 0.0]
    plane = fit_on_plane(cam, rays, phi, geometry.h, 0.05715, start)
    assert np.abs(plane.axis - axis).max() < 1e-6 and np.nanmax(plane.rms_px) < 1e-4
    path = fit_on_path(cam, geometry, rays, phi, theta + 0.05)
    assert np.abs(path.theta - theta).max() < 1e-6
