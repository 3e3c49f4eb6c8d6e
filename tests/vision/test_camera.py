"""Pinhole camera: projection and back-projection agree, with and without lens distortion."""

import numpy as np
import pytest

from coretray_cli.vision.camera import PinholeCamera


def _points(n=200, seed=0):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-0.25, 0.25, n), rng.uniform(0.1, 0.45, n),
                            rng.uniform(-0.12, 0.12, n)])


@pytest.mark.parametrize("which", ["kinect", "distorted"])
def test_ray_of_projected_point_passes_through_it(which, kinect, distorted):
    cam = PinholeCamera(kinect if which == "kinect" else distorted)
    P = _points()
    px = cam.project(P)
    d = cam.rays(px)
    v = P - cam.t
    # distance of each point from its back-projected ray (m)
    miss = np.linalg.norm(v - np.einsum("ij,ij->i", v, d)[:, None] * d, axis=1)
    assert miss.max() < 1e-9
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0)


def test_distortion_round_trip_and_size(kinect, distorted):
    cam = PinholeCamera(distorted)
    v, u = np.mgrid[0:480:37, 0:640:41]
    px = np.column_stack([u.ravel(), v.ravel()]).astype(float)
    back = cam.project(cam.t + cam.rays(px))
    assert np.abs(back - px).max() < 1e-6
    # the barrel distortion moves the image corners by several px
    plain = PinholeCamera(kinect)
    assert np.abs(cam.normalized(px) - plain.normalized(px)).max() * 525 > 5


def test_pose_axes_and_known_projection(kinect):
    cam = PinholeCamera(kinect)
    assert np.allclose(cam.R.T @ cam.R, np.eye(3), atol=1e-12)
    # the camera looks at (0, 0.32, 0): that point images at the principal point
    assert np.allclose(cam.project([[0.0, 0.32, 0.0]])[0], [319.5, 239.5], atol=1e-3)
    # image right is world +x
    assert cam.project([[0.05, 0.32, 0.0]])[0, 0] > 319.5 + 30
    # behind the camera -> NaN
    assert np.isnan(cam.project([cam.t - cam.R[:, 2]])).all()


def test_sphere_image_radius_on_axis(kinect):
    cam = PinholeCamera(kinect)
    centre = cam.t + 0.8 * cam.R[:, 2]
    R_B = 0.05715
    assert cam.sphere_image_radius(centre[None], R_B)[0] == pytest.approx(525 * R_B / np.sqrt(0.8 ** 2 - R_B ** 2))
