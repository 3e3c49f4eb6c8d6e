"""Tracking: exact geometry on perfect detections, and accuracy on synthetic videos."""

import numpy as np
import pytest

from coretray_cli.config.tilt_profile import load_tilt_profile
from coretray_cli.errors import InputError
from coretray_cli.vision.camera import PinholeCamera
from coretray_cli.vision.synth import run_synth
from coretray_cli.vision.search import FrameDetections
from coretray_cli.vision.track import recover_theta, run_track


def _perfect(camera, centres, R_B):
    """Detections exactly at the truth: the true centre ray and the true apparent size."""
    px = camera.project(centres)
    axis = camera.to_camera(centres)
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    beta = np.arcsin(R_B / np.linalg.norm(centres - camera.t, axis=1))
    gamma = np.arccos(axis[:, 2])
    f = 0.5 * (camera.cfg.fx + camera.cfg.fy)
    r_mec = 0.5 * f * (np.tan(gamma + beta) - np.tan(gamma - beta))
    return FrameDetections(px, r_mec, px, axis, beta, 30.0, camera.width, camera.height)


@pytest.mark.parametrize("which", ["kinect", "distorted"])
def test_theta_from_exact_rays_is_exact(which, kinect, geometry, distorted, ball_at):
    cam = PinholeCamera(kinect if which == "kinect" else distorted)
    rng = np.random.default_rng(4)
    theta = rng.uniform(-1.39, 1.39, 300)
    phi = rng.uniform(-0.3, 0.3, 300)
    centres = ball_at(theta, phi)
    det = _perfect(cam, centres, geometry.cfg.ball.radius)
    for centre in ("contour", "mec"):
        res = recover_theta(cam, geometry, det, np.arange(300) / 30.0, phi, centre)
        assert res.found.all()
        assert np.abs(res.theta - theta).max() < 1e-7
        assert np.abs(res.ball_position - centres).max() < 1e-8
        assert res.path_residual.max() < 1e-8


def test_implausible_size_or_position_is_flagged_not_filled(kinect, geometry, ball_at):
    cam = PinholeCamera(kinect)
    theta, phi = np.linspace(-1, 1, 6), np.full(6, -0.1)
    det = _perfect(cam, ball_at(theta, phi), geometry.cfg.ball.radius)
    det.half_angle[1] *= 1.6                 # blob far too big for a ball on the tray
    det.radius_mec[1] *= 1.6
    det.radius_mec[3] = np.nan                # nothing found
    det.axis_refined[3] = np.nan
    # a ray that meets the plane of centres far from the path
    off = cam.to_camera(ball_at(0.0, -0.1) + [0.0, 0.12, 0.0])[0]
    det.axis_refined[4] = off / np.linalg.norm(off)
    res = recover_theta(cam, geometry, det, np.arange(6) / 30.0, phi, "contour")
    assert res.found.tolist() == [True, False, True, False, False, True]
    assert np.isnan(res.theta[[1, 3, 4]]).all() and np.isnan(res.ball_position[[1, 3, 4]]).all()
    assert res.rejected == {"no_ball": 1, "hidden": 0, "size": 1, "off_path": 1}
    assert np.abs(res.theta[[0, 2, 5]] - theta[[0, 2, 5]]).max() < 1e-7


def _synth(tmp, tray_cfg, kinect, repo_root, name, **video):
    path = repo_root / f"configs/tilt/{name}.yaml"
    prof = load_tilt_profile(path)
    prof = prof.model_copy(update={"video": prof.video.model_copy(update=video)})
    return run_synth(tray_cfg, kinect, prof, tmp, profile_path=path), prof


def _errors(res, truth):
    err = np.degrees(res.theta - truth.theta)[res.found]
    return float(np.sqrt(np.mean(err ** 2))), float(np.abs(err).max())


@pytest.fixture(scope="module")
def noisy_run(tmp_path_factory, tray_cfg, kinect, repo_root):
    tmp = tmp_path_factory.mktemp("noisy")
    out, prof = _synth(tmp, tray_cfg, kinect, repo_root, "end_to_end", duration=6.0, noise=4.0)
    return out, prof


def test_synthetic_video_accuracy(noisy_run, tray_cfg, kinect):
    """640x480 mp4v video with 4 DN noise, the ball swinging end to end: theta within
    0.5 deg rms and 2 deg max over the found frames, >= 99 % found."""
    out, prof = noisy_run
    stats = {}
    for centre in ("refined", "mec"):
        res = run_track(out.video, kinect, tray_cfg, out.hall, prof.video.time_offset, centre=centre)
        assert np.allclose(res.time, out.truth.time)
        assert res.found_fraction >= 0.99
        stats[centre] = _errors(res, out.truth)
        # phi from the quantised, smoothed hall log is within about one hall count
        assert np.abs(res.phi - out.truth.phi).max() < 2 * np.pi / 6336
    rms, worst = stats["refined"]
    assert rms <= 0.5 and worst <= 2.0
    # measured: refined ~0.1 deg rms / 0.3 max, MEC ~0.3 deg rms / 1.1 max
    assert stats["refined"][0] < stats["mec"][0]


def test_robust_to_blur_uneven_light_and_distractor(tmp_path, tray_cfg, kinect, repo_root, geometry, ball_at):
    cam = PinholeCamera(kinect)
    # a ball-coloured blob just outside the path where the ball passes at theta ~ 0.9
    c = ball_at(0.9, np.radians(-12.0))[0]
    px = cam.project(c[None])[0]
    r = cam.sphere_image_radius(c[None], geometry.cfg.ball.radius)[0]
    blob = (float(px[0]), float(px[1] - r - 6), 8.0)
    out, prof = _synth(tmp_path, tray_cfg, kinect, repo_root, "end_to_end", duration=6.0,
                       noise=4.0, exposure=1 / 60, uneven_lighting=0.5, distractor=blob)
    res = run_track(out.video, kinect, tray_cfg, out.hall, prof.video.time_offset)
    rms, worst = _errors(res, out.truth)
    assert res.found_fraction >= 0.98
    assert rms <= 1.0


def test_hall_log_must_cover_the_video(noisy_run, tray_cfg, kinect, tmp_path):
    out, prof = noisy_run
    lines = out.hall.read_text().splitlines()
    short = tmp_path / "short.csv"
    short.write_text("\n".join(lines[: len(lines) // 2]) + "\n")
    with pytest.raises(InputError, match="covers") as info:
        run_track(out.video, kinect, tray_cfg, short, prof.video.time_offset)
    assert "short.csv" in info.value.message
    with pytest.raises(InputError, match="covers"):
        run_track(out.video, kinect, tray_cfg, out.hall, -1.0)


@pytest.mark.parametrize("content", [b"", b"this is not a video" * 50])
def test_unreadable_video(tmp_path, tray_cfg, kinect, noisy_run, content):
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(content)
    with pytest.raises(InputError) as info:
        run_track(bad, kinect, tray_cfg, noisy_run[0].hall, 0.0)
    assert "bad.mp4" in info.value.message


def test_decode_ahead_gives_every_frame_in_order_and_stops_early(noisy_run):
    """The threaded reader yields exactly the frames of a plain decode loop, and a consumer
    that stops early stops the decoder (no hang, capture released)."""
    import cv2

    from coretray_cli.vision.video import read_frames

    video = str(noisy_run[0].video)
    cap = cv2.VideoCapture(video)
    plain = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        plain.append(frame)
    cap.release()
    got = list(read_frames(video))
    assert len(got) == len(plain) > 100
    assert all(np.array_equal(a, b) for a, b in zip(got[::17], plain[::17]))
    reader = read_frames(video, prefetch=2, chunk=3)
    first = [next(reader) for _ in range(5)]
    reader.close()
    assert all(np.array_equal(a, b) for a, b in zip(first, plain[:5]))


@pytest.mark.parametrize("offset", [0.0, 8.0, 25.0, 300.0])
def test_widening_search_finds_the_same_blob_as_the_whole_frame(kinect, geometry, ball_at, offset):
    """Wherever the prediction puts the windows (right; off enough to cut the tight window
    but not the configured one; off more; far off), the blob found is the whole frame's,
    contour for contour."""
    from coretray_cli.config.camera import BallColour, Detection
    from coretray_cli.vision.detect import BallDetector
    from coretray_cli.vision.render import Renderer, RenderOptions, TrayScene
    from coretray_cli.vision.search import TrackState, next_blob

    cam = PinholeCamera(kinect)
    c = ball_at(0.4, -0.05)[0]
    frame = Renderer(cam, TrayScene.from_geometry(geometry), RenderOptions(noise=3.0)).render(
        c, -0.05, np.random.default_rng(2))
    det = BallDetector(BallColour(), Detection())
    full = det.find(frame)
    u, v = full.mec_centre
    track = TrackState(u + offset, v - 0.5 * offset, full.mec_radius)
    blob = next_blob(det, frame, track, Detection().roi_scale, 640, 480)
    assert np.array_equal(blob.contour, full.contour) and blob.area == full.area
