"""The compiled inner loops of the outline tracker against their whole-array numpy form
(tests/vision/reference_edges.py): on the profiles of rendered frames and on made-up ones
with the cases that have no edge."""

import numpy as np
import pytest

from coretray_cli.config.camera import BallColour
from coretray_cli.config.footage import FootageSettings
from coretray_cli.vision.camera import PinholeCamera
from coretray_cli.vision.edges import EdgeFinder, fit_circle
from coretray_cli.vision.footage import FootageRenderer
from coretray_cli.vision.render import TrayScene

from . import reference_edges as ref


def _same(a, b):
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and a.dtype == b.dtype
    assert np.array_equal(np.isnan(a), np.isnan(b))
    np.testing.assert_array_equal(a[~np.isnan(a)], b[~np.isnan(b)])


def _check_locate(finder, prof, t, radius, band, half):
    got = finder._locate(prof, t, radius, band, half)
    want = ref.locate(finder, prof, t, radius, band, half)
    for a, b in zip(got, want):
        _same(a, b)
    return got


def test_rays_match_the_array_form_on_rendered_frames(distorted, geometry, ball_at):
    """Bit for bit (the same float32 operations in the same order): the samples, the edge
    search on them, the points kept."""
    cam = PinholeCamera(distorted)
    r = FootageRenderer(cam, TrayScene.from_geometry(geometry), FootageSettings(samples=4), 4.0, 0.7)
    finder = EdgeFinder(BallColour(), "srgb")
    rng = np.random.default_rng(5)
    found = 0
    for theta in (-0.9, 0.1, 1.0):
        c = ball_at(theta, -0.15)
        frame = r.render(c, -0.15, np.zeros(1), rng)
        px, rad = cam.project(c)[0], float(cam.sphere_image_radius(c, 0.05715)[0])
        for off in ([0.0, 0.0], [2.5, -1.5], [9.0, 4.0], [0.31, 0.77]):
            e = finder.find(frame, px + off, rad, 8.0, band=3.0)
            t, prof, in_image = ref.sample(finder, frame, px + off, rad, 8.0)
            _same(e.distances, t)
            _same(e.in_image, in_image)
            _same(e.profiles, prof)
            for radius, band in ((rad, 3.0), (rad + rng.normal(0, 1.0, len(e.profiles)), 1.5), (rad, None)):
                te, contrast, width = _check_locate(finder, e.profiles, e.distances, radius, band, 6.0)
                found += np.isfinite(te).sum()
            te, contrast, width = finder._locate(e.profiles, e.distances, rad, 3.0, 5.0)
            pts, kept = ref.select(finder, te, contrast, width, e.in_image, px + off)
            _same(e.points, pts)
            _same(e.contrast, kept)
    assert found > 0.5 * 3 * 4 * 3 * 64
    # rays that leave the image: cut off where the ball is near the frame's edge, none inside it
    for centre in ([5.0, 240.0], [636.0, 3.0], [-80.0, -80.0]):
        e = finder.find(frame, np.array(centre), 30.0, 8.0, band=3.0)
        t, prof, in_image = ref.sample(finder, frame, centre, 30.0, 8.0)
        _same(e.in_image, in_image)
        if prof is not None:
            _same(e.profiles, prof)
        else:
            assert not np.isfinite(e.points).any()


def test_ray_edges_match_the_array_form_where_there_is_no_edge():
    finder = EdgeFinder(BallColour(), "srgb")
    rng = np.random.default_rng(1)
    t = (5.0 + 0.5 * np.arange(40)).astype(np.float32)
    steps = 60.0 / (1 + np.exp((t[None, :] - rng.uniform(8, 20, (64, 1))) / rng.uniform(0.3, 3, (64, 1))))
    cases = [
        (steps + rng.normal(0, 4, (64, 40))).astype(np.float32),      # noisy falls of all widths
        np.full((64, 40), 7.0, np.float32),                            # flat: no fall, 0/0 crossings
        np.tile(np.linspace(0, 50, 40, dtype=np.float32), (64, 1)),   # rising: no fall at all
        rng.normal(0, 1, (64, 40)).astype(np.float32),                 # noise below the contrast floor
    ]
    for prof in cases:
        for radius, band, half in ((12.0, 3.0, 4.0), (12.0, None, 2.0), (rng.uniform(6, 20, 64), 1.5, 8.0),
                                   (40.0, 1.0, 0.2)):
            _check_locate(finder, prof, t, radius, band, half)


def test_circle_fit_matches_the_array_form():
    """Same inliers, and the circle to 1e-6 px, on arcs with outliers, gaps and lines."""
    rng = np.random.default_rng(2)
    for trial in range(200):
        n = int(rng.integers(4, 80))
        a = rng.uniform(0, rng.uniform(0.3, 2 * np.pi), n)
        R = rng.uniform(5, 80)
        pts = np.column_stack([300 + R * np.cos(a), 200 + R * np.sin(a)]) + rng.normal(0, 0.3, (n, 2))
        bad = rng.random(n) < 0.2
        pts[bad] += rng.normal(0, 6, (bad.sum(), 2))
        pts[rng.random(n) < 0.1] = np.nan
        if trial % 25 == 0:
            pts[:, 1] = 200.0 + 0.5 * pts[:, 0]                       # collinear: no circle
        got, want = fit_circle(pts), ref.fit_circle(pts)
        assert (got is None) == (want is None), trial
        if got is not None:
            c, r, use, rms = want
            assert np.array_equal(got.inliers, use)
            # Cramer's rule against LU on normal equations of coordinates ~300 px (condition ~1e9)
            assert np.allclose(got.centre, c, rtol=0, atol=1e-6) and got.radius == pytest.approx(r, abs=1e-6)
            assert got.rms_px == pytest.approx(rms, abs=1e-6)


@pytest.mark.parametrize("response", ["srgb", "linear"])
def test_chroma_image_matches_opencvs_lookup_and_transform(response):
    """The fused chroma image against OpenCV's LUT then transform, on random pixels and on a
    window cut out of a larger frame (not contiguous): equal to float32 rounding."""
    import cv2

    finder = EdgeFinder(BallColour(), response)
    rng = np.random.default_rng(4)
    frame = rng.integers(0, 256, (120, 160, 3), dtype=np.uint8)
    for img in (frame, frame[17:90, 33:121]):
        want = cv2.transform(cv2.LUT(img, finder._table), finder.w[None, :].astype(np.float32))
        got = finder.chroma(img)
        assert got.dtype == np.float32 and got.shape == img.shape[:2]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-4)
