"""Ball detection on rendered frames of known truth: the paper's minimum enclosing circle
against the silhouette-cone fit."""

import numpy as np
import pytest

from coretray_cli.config.camera import BallColour, Detection
from coretray_cli.vision.camera import PinholeCamera
from coretray_cli.vision.cone import fit_cone, fit_cones
from coretray_cli.vision.detect import BallDetector
from coretray_cli.vision.render import Renderer, RenderOptions, TrayScene


def _frames(cam_cfg, geometry, n=40, seed=1, **opts):
    rng = np.random.default_rng(seed)
    r = Renderer(PinholeCamera(cam_cfg), TrayScene.from_geometry(geometry), RenderOptions(**opts))
    theta = rng.uniform(-1.35, 1.35, n)
    phi = rng.uniform(-0.25, 0.25, n)
    centres = geometry.ball_center_world(theta, phi)
    return r, [r.render(c, p, rng) for c, p in zip(centres, phi)], r.camera.project(centres), centres


def _errors(camera, frames, truth, **find):
    det = BallDetector(BallColour(), Detection())
    blobs = [det.find(f) for f in frames]
    mec = np.array([b.mec_centre for b in blobs]) - truth
    cones = fit_cones(camera, [b.contour for b in blobs], (camera.width, camera.height))
    ref = camera.project(camera.t + np.array([c.axis for c in cones]) @ camera.R.T) - truth
    return mec, ref, cones


def _rms(e):
    return float(np.sqrt(np.mean(np.sum(e ** 2, axis=1))))


@pytest.mark.parametrize("which", ["kinect", "distorted"])
def test_refined_centre_beats_minimum_enclosing_circle(which, kinect, geometry, distorted):
    cfg = kinect if which == "kinect" else distorted
    r, frames, truth, centres = _frames(cfg, geometry, noise=3.0)
    mec, ref, cones = _errors(r.camera, frames, truth)
    # measured on 40 noisy 640x480 frames: MEC about 0.8 px rms, refined about 0.1 px
    assert _rms(ref) < 0.2
    assert _rms(mec) > 3 * _rms(ref)
    # the fitted half-angle is the ball's: sin(beta) = R_B / distance (to 2 %)
    dist = np.linalg.norm(centres - r.camera.t, axis=1)
    ratio = np.sin([c.half_angle for c in cones]) * dist / geometry.cfg.ball.radius
    assert np.abs(ratio - 1).max() < 0.02


def test_mec_error_is_the_perspective_shift_of_the_ellipse(kinect, geometry):
    """The MEC centre is the image ellipse's centre, displaced radially outwards from the
    projection of the ball's centre by f [ (tan(g+b) + tan(g-b)) / 2 - tan g ]."""
    r, frames, truth, _ = _frames(kinect, geometry, noise=0.0, seed=3)
    cam = r.camera
    mec, ref, cones = _errors(cam, frames, truth)
    rays = cam.rays_camera(truth)
    gamma = np.arccos(rays[:, 2])
    beta = np.array([c.half_angle for c in cones])
    shift = 525 * (0.5 * (np.tan(gamma + beta) + np.tan(gamma - beta)) - np.tan(gamma))
    radial = (truth - [319.5, 239.5]) / np.linalg.norm(truth - [319.5, 239.5], axis=1, keepdims=True)
    predicted = shift[:, None] * radial
    assert np.abs(predicted).max() > 1.0            # the bias is real at these off-axis angles
    assert _rms(mec - predicted) < 0.35 * _rms(predicted)
    assert _rms(ref) < 0.15


def test_touching_distractor_does_not_move_the_refined_centre(kinect, geometry, ball_at):
    cam = PinholeCamera(kinect)
    c = ball_at(0.6, -0.1)[0]
    px = cam.project(c[None])[0]
    radius = cam.sphere_image_radius(c[None], 0.05715)[0]
    blob = (px[0] + radius + 6, px[1] + 4, 9.0)          # overlaps the ball's rim
    r = Renderer(cam, TrayScene.from_geometry(geometry), RenderOptions(noise=3.0, distractor=blob))
    frame = r.render(c, -0.1, np.random.default_rng(0))
    found = BallDetector(BallColour(), Detection()).find(frame)
    cone = fit_cone(cam, found.contour, (640, 480))
    ref_px = cam.project(cam.t + cam.R @ cone.axis)[0]
    assert np.linalg.norm(found.mec_centre - px) > 2.0       # the enclosing circle swallows it
    assert np.linalg.norm(ref_px - px) < 0.4
    assert cone.n_inliers < len(found.contour) - 10


def test_no_ball_and_wrapping_hue(kinect):
    det = BallDetector(BallColour(), Detection())
    grey = np.full((480, 640, 3), 128, np.uint8)
    assert det.find(grey) is None
    red = grey.copy()
    red[100:140, 200:240] = (20, 20, 230)                    # red: hue ~ 0/180
    wrap = BallDetector(BallColour(hsv_lower=(170, 120, 50), hsv_upper=(8, 255, 255)), Detection())
    blob = wrap.find(red)
    assert blob is not None and np.allclose(blob.mec_centre, [219.5, 119.5], atol=0.6)
    assert det.find(red) is None                             # not orange


def test_window_search_flags_a_cut_blob(kinect, geometry, ball_at):
    cam = PinholeCamera(kinect)
    c = ball_at(0.3, -0.1)[0]
    px = cam.project(c[None])[0]
    frame = Renderer(cam, TrayScene.from_geometry(geometry), RenderOptions()).render(c, -0.1)
    det = BallDetector(BallColour(), Detection())
    full = det.find(frame)
    u, v = (int(x) for x in px)
    inside = det.find(frame, (u - 70, v - 70, u + 70, v + 70))
    assert not inside.touches_window
    assert np.allclose(inside.mec_centre, full.mec_centre) and inside.area == full.area
    cut = det.find(frame, (u - 70, v - 70, u + 10, v + 70))
    assert cut.touches_window and cut.area < 0.8 * full.area
