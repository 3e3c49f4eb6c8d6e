"""Camera calibration: intrinsics from rendered board views, the pose from a board on the
tray and from a run, the camera file's schema, and what `calibrate` refuses."""

import numpy as np
import pytest
import yaml

from coretray_cli.cli import main
from coretray_cli.config.base import parse_config
from coretray_cli.config.board import BoardVideo, load_board_video
from coretray_cli.config.camera import CAMERA_SCHEMA_VERSION, load_camera
from coretray_cli.config.tilt_profile import TiltProfile, load_tilt_profile
from coretray_cli.errors import InputError
from coretray_cli.tray.geometry import rot_x
from coretray_cli.vision.board import Board
from coretray_cli.vision.calibrate import (calibrate_intrinsics, collect_views, distortion_error,
                                           distortion_errors, mapping_error, pose_from_board,
                                           tray_from_board, undistortion_error)
from coretray_cli.vision.camera import PinholeCamera
from coretray_cli.vision.footage import FootageRenderer
from coretray_cli.vision.selfcal import _rotvec_matrix, rotation_angle_deg, run_pose_calibration
from coretray_cli.vision.synth import run_board_synth, run_synth
from coretray_cli.vision.track import run_track


def _cli(*args) -> int:
    with pytest.raises(SystemExit) as info:
        main([str(a) for a in args])
    return info.value.code


@pytest.fixture(scope="module")
def webcam(repo_root):
    return load_camera(repo_root / "configs/camera/webcam_hostile.yaml")


@pytest.fixture(scope="module")
def board_views(tmp_path_factory, repo_root, webcam):
    """15 ChArUco views (PNG stills and an mp4v video) rendered through the distorted
    webcam under the hostile lamp."""
    spec = load_board_video(repo_root / "configs/calibration/charuco_video.yaml")
    spec = spec.model_copy(update={"views": 15, "hold": 1})
    out = tmp_path_factory.mktemp("board")
    res = run_board_synth(spec, webcam, out)
    return out, spec, res


@pytest.mark.slow
def test_intrinsics_from_15_rendered_views(board_views, webcam):
    """The targets: fx, fy within 0.5 %, cx, cy within 1 px, and the distortion within
    0.1 px everywhere over the image, its corners included (the largest error on a grid of
    every 8th pixel and the last row and column: the calibrated k1, k2, p1, p2 against the
    true ones on the same rays, at the true focal length); the intrinsics also within three
    of their reported standard deviations. The 16x11 board filling the frame in the
    stratified plan, corners with one whole marker beside them: over seeds 3-22 fx was off by
    at most 0.05 %, the principal point by 0.18 px, the distortion by 0.016-0.079 px at its
    worst point (rms over the image 0.006-0.022 px)."""
    out, spec, _ = board_views
    views, refused, size = collect_views(sorted((out / "views").glob("*.png")), Board(spec.board))
    res = calibrate_intrinsics(views, size, refused)
    K, D = res.K, res.distortion
    true = (webcam.fx, webcam.fy, webcam.cx, webcam.cy)
    for est, t, sigma in zip((K[0, 0], K[1, 1], K[0, 2], K[1, 2]), true, res.sigma):
        assert abs(est - t) < 3 * sigma
    assert abs(K[0, 0] / webcam.fx - 1) < 0.005 and abs(K[1, 1] / webcam.fy - 1) < 0.005
    assert abs(K[0, 2] - webcam.cx) < 1.0 and abs(K[1, 2] - webcam.cy) < 1.0
    Dt = webcam.distortion.coefficients()
    errors = distortion_errors(webcam.K, Dt, D, size)
    assert errors.max() < 0.1 and np.sqrt(np.mean(errors ** 2)) < 0.03
    assert distortion_error(webcam.K, Dt, D, size) == errors.max()
    # the whole camera, focal length and principal point included: 0.03-0.32 px over the
    # seeds; each camera's own undistortion map: 0.02-0.11 px
    assert mapping_error(webcam.K, Dt, K, D, size) < 0.5
    assert undistortion_error(webcam.K, Dt, K, D, size) < 0.15
    assert res.rms_px < 0.2 and len(res.used) >= 14


def test_calibrate_command_writes_a_camera_file_track_reads(board_views, tmp_path, repo_root, capsys):
    out, _, _ = board_views
    views = sorted((out / "views").glob("*.png"))
    cam_out = tmp_path / "cam.yaml"
    assert _cli("calibrate", "--camera", repo_root / "configs/camera/webcam_hostile.yaml",
                "--board", out / "board.yaml", *sum((["--views", v] for v in views), []), "-o", cam_out) == 0
    text = capsys.readouterr().out
    assert "per-view rms" in text and "intrinsics from" in text
    cfg = load_camera(cam_out)
    assert cfg.schema_version == CAMERA_SCHEMA_VERSION and cfg.calibration.intrinsics.rms_px < 0.5
    assert len([v for v in cfg.calibration.intrinsics.views if v.refused is None]) >= 10
    # an older schema in a file calibrate wrote: one line, exit 2, nothing written
    data = yaml.safe_load(cam_out.read_text())
    data["schema_version"] = 1
    old = tmp_path / "old.yaml"
    old.write_text(yaml.safe_dump(data))
    target = tmp_path / "again.yaml"
    assert _cli("calibrate", "--camera", old, "--board", out / "board.yaml", "--views", views[0],
                "-o", target) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "old.yaml" in err[0] and "schema_version" in err[0] and "older" in err[0]
    assert not target.exists()


def test_too_few_views_and_no_board_are_refused(board_views, tmp_path, repo_root, capsys):
    out, _, _ = board_views
    target = tmp_path / "cam.yaml"
    few = sorted((out / "views").glob("*.png"))[:5]
    assert _cli("calibrate", "--camera", repo_root / "configs/camera/webcam_hostile.yaml",
                "--board", out / "board.yaml", *sum((["--views", v] for v in few), []), "-o", target) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "usable board views (need 10)" in err[0] and not target.exists()
    # a video with no board in it
    novideo = repo_root / "sample_runs/release/video.mp4"
    assert _cli("calibrate", "--camera", repo_root / "configs/camera/webcam_hostile.yaml",
                "--board", out / "board.yaml", "--views", novideo, "--every", 60, "-o", target) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "board not found" in err[0] and not target.exists()


def test_pose_from_a_board_on_the_tray(repo_root, webcam):
    """A ChArUco board lying on the tray at a stated pose, tray tilted by 5 deg: the camera's
    pose within 0.3 deg and 3 mm (one image, PnP of its corners; the intrinsics known), and
    within three of its reported standard deviations."""
    from coretray_cli.config.board import load_board

    spec = load_board_video(repo_root / "configs/calibration/charuco_video.yaml")
    board = Board(load_board(repo_root / "configs/calibration/tray_board.yaml"))
    tex, ext = board.texture()
    cam = PinholeCamera(webcam)
    T_tb = tray_from_board(-0.16, 0.45, 0.0, 0.0)          # the board's first corner, face up
    phi = np.radians(5.0)
    Rx = np.eye(4)
    Rx[:3, :3] = rot_x(phi)[0]
    img = FootageRenderer(cam, None, spec.video.footage, 4.0, 0.7).render_board(
        tex, ext, Rx @ T_tb, np.random.default_rng(1))
    import cv2

    view, why = board.find(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), "tray")
    assert view is not None, why
    pose = pose_from_board(webcam.K, webcam.distortion.coefficients(), view, T_tb, phi)
    T = np.asarray(webcam.world_from_camera)
    rot = rotation_angle_deg(T[:3, :3], pose.world_from_camera[:3, :3])
    pos = np.linalg.norm(pose.world_from_camera[:3, 3] - T[:3, 3])
    assert view.object_points.shape[0] >= 15
    assert rot < 0.3 and pos < 3e-3
    assert rot < 3 * np.linalg.norm(pose.rotation_sigma_deg) and 1e3 * pos < 3 * np.linalg.norm(pose.position_sigma_mm)


@pytest.fixture(scope="module")
def swing(tmp_path_factory, tray_cfg, repo_root, webcam):
    """The 10 s hostile swing filmed by the webcam (4 rays per pixel to keep the test short)."""
    prof = load_tilt_profile(repo_root / "configs/tilt/hostile_swing.yaml")
    data = prof.model_dump(mode="json")
    data["video"]["footage"]["samples"] = 4
    prof = parse_config(data, TiltProfile)
    return run_synth(tray_cfg, webcam, prof, tmp_path_factory.mktemp("swing")), prof


def _theta_rms(res, truth):
    e = np.degrees(res.theta - truth.theta)[res.found]
    return float(np.sqrt(np.mean(e ** 2)))


@pytest.mark.slow
def test_pose_from_a_run(swing, tray_cfg, webcam):
    """The camera file off by 3 deg and 2 cm, the 10 s hostile swing. Targets: the pose within
    0.2 deg and 2 mm and theta rms within 1.2x that with the true camera; met on this run
    (0.04 deg, 0.5 mm; theta 0.089 against 0.098 deg rms). Theta free per frame left a weak
    direction (a turn of the camera about the tray's normal looks like a shift of theta) along
    which the outlines' position-dependent errors moved the pose 0.7 deg and 13 mm; theta held
    to the tray's equation of motion ties its zero to gravity through the hall's phi, and the
    outlines' sizes (with their common offset fitted) tell the distance. The error is within
    three of the reported standard deviations."""
    out, prof = swing
    T = np.asarray(webcam.world_from_camera)
    Tp = T.copy()
    Tp[:3, :3] = _rotvec_matrix(np.radians(3.0) * np.array([0.6, -0.48, 0.64])) @ T[:3, :3]
    Tp[:3, 3] += 0.02 * np.array([0.0, 0.6, -0.8])
    wrong = webcam.model_copy(update={"world_from_camera": tuple(map(tuple, Tp.tolist()))})
    fit = run_pose_calibration(out.video, wrong, tray_cfg, out.hall, prof.video.time_offset)
    Tf = fit.world_from_camera
    rot, pos = rotation_angle_deg(T[:3, :3], Tf[:3, :3]), np.linalg.norm(Tf[:3, 3] - T[:3, 3])
    assert fit.residual_rms_px < 0.3 and fit.converged
    assert np.all(np.isfinite(fit.rotation_sigma_deg)) and np.all(fit.position_sigma_mm > 0)
    assert rot < 3 * np.linalg.norm(fit.rotation_sigma_deg) and rot < 0.2
    assert np.all(np.abs(1e3 * (Tf[:3, 3] - T[:3, 3])) < 3 * fit.position_sigma_mm) and pos < 2e-3
    fixed = webcam.model_copy(update={"world_from_camera": tuple(map(tuple, Tf.tolist()))})
    before = _theta_rms(run_track(out.video, wrong, tray_cfg, out.hall, prof.video.time_offset), out.truth)
    after = _theta_rms(run_track(out.video, fixed, tray_cfg, out.hall, prof.video.time_offset), out.truth)
    true = _theta_rms(run_track(out.video, webcam, tray_cfg, out.hall, prof.video.time_offset), out.truth)
    assert after < 1.2 * true and after < before / 20


def test_a_ball_that_never_moves_is_refused(tmp_path, tray_cfg, repo_root, capsys):
    prof = parse_config({"name": "still", "theta0_deg": 0, "tilt": {"kind": "constant", "phi_deg": -8},
                         "video": {"duration": 1.0, "time_offset": 0.2}}, TiltProfile)
    cam = repo_root / "configs/camera/kinect_v1.yaml"
    run_synth(tray_cfg, load_camera(cam), prof, tmp_path / "run", camera_path=cam)
    capsys.readouterr()
    target = tmp_path / "cam.yaml"
    assert _cli("calibrate", "--camera", cam, "--run", tmp_path / "run/video.mp4", "-o", target) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "hardly moves" in err[0] and "no pose information" in err[0]
    assert not target.exists()


def test_board_and_camera_schema_checks(tmp_path, repo_root):
    with pytest.raises(InputError, match="marker"):
        parse_config({"board": {"kind": "charuco", "columns": 5, "rows": 4, "square": 0.03}}, BoardVideo)
    data = yaml.safe_load((repo_root / "configs/camera/kinect_v1.yaml").read_text())
    data["schema_version"] = CAMERA_SCHEMA_VERSION + 1
    p = tmp_path / "new.yaml"
    p.write_text(yaml.safe_dump(data))
    with pytest.raises(InputError, match="newer than this coretray reads"):
        load_camera(p)
    del data["schema_version"]                          # a hand-written file of the old format
    p.write_text(yaml.safe_dump(data))
    assert load_camera(p).schema_version == 1


def _synthetic_cones(kinect, geometry, times, *, noise_px=0.0, seed=0):
    """The exact silhouette cones (camera-frame axes, half-angles) of the ball on a swing
    seen by the Kinect at the hall times ``times`` (the tilt 5 deg about the axis at 0.7 Hz,
    theta 35 deg at 0.35 Hz), with Gaussian noise of noise_px (px at the focal length) on
    each axis across the ray, and the tilt phi(t) (rad)."""
    def phi_of_time(t):
        return np.radians(5.0) * np.sin(2 * np.pi * 0.7 * np.asarray(t, float))

    cam = PinholeCamera(kinect)
    theta = np.radians(35.0) * np.sin(2 * np.pi * 0.35 * times)
    X = (geometry.ball_center_world(theta, phi_of_time(times)) - cam.t) @ cam.R
    dist = np.linalg.norm(X, axis=1)
    axes = X / dist[:, None]
    if noise_px:
        f = 0.5 * (kinect.fx + kinect.fy)
        e1 = np.cross(axes, [0.0, 0.0, 1.0])
        e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
        e2 = np.cross(axes, e1)
        n = np.random.default_rng(seed).normal(0.0, noise_px / f, (len(times), 2))
        axes = axes + n[:, :1] * e1 + n[:, 1:] * e2
        axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    beta = np.arcsin(float(geometry.cfg.ball.radius) / dist)
    return axes, beta, theta, phi_of_time


def test_fitted_time_offset_is_right_after_all_rounds(monkeypatch, kinect, tray_cfg, geometry):
    """A run filmed with the clock 30 ms later than stated: the whole run calibration (its
    rounds) recovers the offset, not the stated one plus 30 ms per round. The video's
    detection is replaced by the exact cones of the ball's path (a sinusoid, not a solution
    of the tray's equation of motion: theta free per frame)."""
    import coretray_cli.tray.tilt as tilt_mod
    import coretray_cli.vision.geometry as vgeom
    import coretray_cli.vision.search as search
    import coretray_cli.vision.selfcal as selfcal
    import coretray_cli.vision.track as track
    import coretray_cli.vision.video as video
    from types import SimpleNamespace

    fps, n, true_offset, stated = 30.0, 150, 0.23, 0.20
    t_true = true_offset + np.arange(n) / fps
    axes, beta, _, phi_of_time = _synthetic_cones(kinect, geometry, t_true)
    t_log = np.linspace(0.0, 6.0, 601)

    class Log:
        t = t_log

        def smooth(self):
            return SimpleNamespace(phi=phi_of_time)

    monkeypatch.setattr(video, "probe_video", lambda path: SimpleNamespace(fps=fps, frame_count=n))
    monkeypatch.setattr(tilt_mod, "read_tilt_log", lambda path, cfg: Log())
    monkeypatch.setattr(vgeom, "BallPrior", lambda *a, **k: None)
    monkeypatch.setattr(search, "detect_video", lambda *a, **k: SimpleNamespace(n_frames=n, fps=fps))
    monkeypatch.setattr(selfcal, "_circle_cones", lambda camera, det: (axes, beta))
    monkeypatch.setattr(track, "fit_outlines", lambda camera, geometry, det, phi: SimpleNamespace(
        seen=np.ones(n, bool), visible=np.ones(n), axis=axes, beta=beta, plane=SimpleNamespace(axis=axes)))
    fit = run_pose_calibration("run.mp4", kinect, tray_cfg, "hall.csv", stated, fit_time=True, motion=False)
    assert abs(fit.time_offset - true_offset) < 1e-4 and fit.converged
    cam = PinholeCamera(kinect)
    assert rotation_angle_deg(cam.R, fit.world_from_camera[:3, :3]) < 1e-3
    assert np.linalg.norm(fit.world_from_camera[:3, 3] - cam.t) < 1e-5


def test_pose_from_run_variance_counts_only_informative_rows(monkeypatch, kinect, geometry):
    """Cones with 0.2 px of noise across the ray, the size without weight: the residual's
    variance divides by the centre rows less the unknowns (2n - n - 7), so it estimates the
    noise's, and the rms is over the centre rows; rows of zeros counted as observations made
    the sigmas too small by about sqrt(2)."""
    from coretray_cli.vision import selfcal

    monkeypatch.setattr(selfcal, "BETA_WEIGHT", 0.0)
    cam = PinholeCamera(kinect)
    n, noise = 60, 0.2
    times = 0.2 + np.arange(n) / 10.0
    axes, beta, theta, phi_of_time = _synthetic_cones(kinect, geometry, times, noise_px=noise, seed=3)
    fit = selfcal.calibrate_pose(cam, geometry, axes, beta, theta, times, phi_of_time, fit_time=True,
                                 time_offset=0.0)
    assert len(fit.frames) == n
    sol, n_pose = selfcal._solve_pose(cam, geometry, axes, beta, theta, times, phi_of_time, True)
    r = sol.fun[np.abs(sol.fun) > 0]                    # the informative rows
    assert len(r) == 2 * n
    s2 = float(r @ r) / (2 * n - (n + n_pose))
    J = np.asarray(sol.jac)
    cov = s2 * np.linalg.inv(J.T @ J)
    assert fit.time_offset_sigma == pytest.approx(np.sqrt(cov[6, 6]), rel=1e-6)
    assert fit.residual_rms_px == pytest.approx(np.sqrt(np.mean(r ** 2)), rel=1e-9)
    assert abs(s2 / noise ** 2 - 1) < 0.3


def test_the_outlines_size_offset_is_found_and_the_pose_kept(kinect, geometry):
    """Exact cones whose outlines are all 0.2 px smaller than the ball's (as edge finding
    makes them), the size weighted: the fit finds the offset to 0.01 px and keeps the
    pose; taken at face value the sizes would put the ball 0.5 % farther."""
    from coretray_cli.vision import selfcal

    assert selfcal.BETA_WEIGHT > 0
    cam = PinholeCamera(kinect)
    times = 0.2 + np.arange(60) / 10.0
    axes, beta, theta, phi_of_time = _synthetic_cones(kinect, geometry, times)
    fit = selfcal.calibrate_pose(cam, geometry, axes, beta - 0.2 / kinect.fx, theta, times, phi_of_time)
    assert fit.size_offset_px == pytest.approx(-0.2, abs=0.01)
    assert np.linalg.norm(fit.world_from_camera[:3, 3] - cam.t) < 1e-4
    assert rotation_angle_deg(cam.R, fit.world_from_camera[:3, :3]) < 0.01


class _SwingTilt:
    """phi(t) = -12 deg - 7 deg cos(2 pi 0.87 t) (rad) with its derivatives: the hostile swing's pump."""

    w, amp, mean = 2 * np.pi * 0.87, np.radians(7.0), np.radians(-12.0)

    def phi(self, t):
        return self.mean - self.amp * np.cos(self.w * np.asarray(t, float))

    def phi_dot(self, t):
        return self.amp * self.w * np.sin(self.w * np.asarray(t, float))

    def phi_ddot(self, t):
        return self.amp * self.w ** 2 * np.cos(self.w * np.asarray(t, float))


@pytest.fixture(scope="module")
def pumped_ball(tray_cfg):
    """The hardware tray's ball from rest at -72 deg under the pumped tilt, 30 frames/s over 5 s."""
    from coretray_cli.tray.simulate import simulate_tray

    times = np.arange(150) / 30.0
    sim = simulate_tray(tray_cfg, _SwingTilt(), times, np.radians(-72.0))
    assert not sim.events and np.ptp(sim.theta) > np.radians(60)
    return times, sim.theta


def _motion(tray_cfg):
    from coretray_cli.tray.dynamics import tray_dynamics
    from coretray_cli.vision.motion import MotionPrior

    return MotionPrior(tray_dynamics(tray_cfg), _SwingTilt(), (0.0, 10.0), float(tray_cfg.damping.c), 1 / 30.0)


def test_a_simulated_ball_obeys_the_motion_rows_and_a_shifted_one_does_not(tray_cfg, pumped_ball):
    """Numerov's form of the theta equation holds for a simulated ball to within 1e-3
    rad/s^2 rms at 30 frames/s (the plain central difference misses by its truncation error,
    several times more); theta shifted by 0.2 deg, as a camera turned about the tray's normal
    would show it, misses by about g |sin phi| / (R (1 + K^2 sec^2 alpha / R_B^2)) times the
    shift at theta = 0, on average over the swing 20x more."""
    times, theta = pumped_ball
    motion = _motion(tray_cfg)
    k = np.arange(2, len(theta) - 2)
    window = k + np.arange(-2, 3)[:, None]
    miss = motion.acceleration_miss(theta[window], times[k])
    assert np.sqrt(np.mean(miss ** 2)) < 1e-3
    plain = (theta[k + 1] - 2 * theta[k] + theta[k - 1]) * 900.0 - motion.accelerations(
        theta[k - 1], theta[k], theta[k + 1], times[k])
    assert np.sqrt(np.mean(plain ** 2)) > 3 * np.sqrt(np.mean(miss ** 2))
    shift = np.radians(0.2)
    shifted = motion.acceleration_miss(theta[window] + shift, times[k])
    assert np.sqrt(np.mean(shifted ** 2)) > 20 * np.sqrt(np.mean(miss ** 2))
    w2 = tray_cfg.gravity * np.abs(np.sin(_SwingTilt().phi(times[k]))) * np.cos(theta[k]) / (
        tray_cfg.tray.R * (1 + tray_cfg.ball.K ** 2 / (np.cos(np.radians(30)) * tray_cfg.ball.radius) ** 2))
    assert np.median(np.abs(shifted - miss) / (w2 * shift)) == pytest.approx(1.0, abs=0.25)


def test_the_motion_rows_fix_the_weak_direction_and_carry_frames_without_an_outline(monkeypatch, kinect, tray_cfg,
                                                                                   geometry, pumped_ball):
    """Exact cones of the simulated ball with 0.1 px of noise, two frames in five without an
    outline, the camera file right, the centres alone (the size without weight). Theta free per frame leaves the turn about the tray's
    normal to the tilt's swing alone (reported 1-sigma about the world x axis about 0.55 deg);
    held to the equation of motion (gravity's down known through the hall's phi) the fit
    reports 4x less, finds the pose within 0.15 deg and 2 mm and theta within 0.1 deg rms,
    and the frames without an outline get a theta from the equation alone."""
    from coretray_cli.vision import selfcal

    monkeypatch.setattr(selfcal, "BETA_WEIGHT", 0.0)
    times, theta = pumped_ball
    cam = PinholeCamera(kinect)
    phi_of_time = _SwingTilt().phi
    X = (geometry.ball_center_world(theta, phi_of_time(times)) - cam.t) @ cam.R
    dist = np.linalg.norm(X, axis=1)
    axes = X / dist[:, None]
    e1 = np.cross(axes, [0.0, 0.0, 1.0])
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(axes, e1)
    n = np.random.default_rng(5).normal(0.0, 0.1 / kinect.fx, (len(times), 2))
    axes = axes + n[:, :1] * e1 + n[:, 1:] * e2
    beta = np.arcsin(float(tray_cfg.ball.radius) / dist)
    hidden = np.arange(len(times)) % 5 >= 3
    axes[hidden] = np.nan
    guess = theta + np.radians(1.0)
    motion = _motion(tray_cfg)
    free = selfcal.calibrate_pose(cam, geometry, axes, beta, guess, times, phi_of_time)
    held = selfcal.calibrate_pose(cam, geometry, axes, beta, guess, times, phi_of_time, motion=motion)
    assert held.rotation_sigma_deg[0] < free.rotation_sigma_deg[0] / 3
    T = held.world_from_camera
    assert rotation_angle_deg(cam.R, T[:3, :3]) < 0.15 and np.linalg.norm(T[:3, 3] - cam.t) < 2e-3
    assert np.all(np.abs(1e3 * (T[:3, 3] - cam.t)) < 3 * held.position_sigma_mm)
    assert np.degrees(np.sqrt(np.mean((held.theta - theta[held.frames]) ** 2))) < 0.1
    lay = selfcal._layout(held.frames, guess, geometry, motion)
    assert set(np.flatnonzero(hidden)[3:-3]) <= set(lay.frames)     # carried by the equation alone


def _fake_views(n):
    from types import SimpleNamespace

    return [SimpleNamespace(name=f"v{i}", object_points=np.full((4, 3), float(i)),
                            image_points=np.zeros((4, 2))) for i in range(n)]


def _fake_calibration(monkeypatch, bad_per_call):
    """cv2.calibrateCameraExtended replaced: call k finds the views bad_per_call[k] (indices)
    at 2 px, the others at 0.1 + index/1000 px; fx is the number of views calibrated."""
    import cv2

    calls = []

    def fake(obj, img, size, K, D, flags=0, criteria=None):
        ids = [int(o[0, 0]) for o in obj]
        bad = bad_per_call[len(calls)] if len(calls) < len(bad_per_call) else ()
        calls.append(ids)
        per_view = np.array([2.0 if i in bad else 0.1 + i / 1000 for i in ids])
        K = np.array([[float(len(ids)), 0, 320], [0, 500.0, 240], [0, 0, 1]])
        return 0.1, K, np.zeros(5), None, None, np.ones(18), None, per_view[:, None]

    monkeypatch.setattr(cv2, "calibrateCameraExtended", fake)
    return calls


def test_intrinsics_come_from_the_views_kept_after_the_last_refusal(monkeypatch):
    """A new view refused in every round: after the last refusal the camera is calibrated
    again, so K, the per-view errors and the views used agree."""
    from coretray_cli.vision.calibrate import REFUSAL_ROUNDS

    calls = _fake_calibration(monkeypatch, [(0,), (1,), (2,), (3,), (4,)])
    res = calibrate_intrinsics(_fake_views(15), (640, 480))
    assert len(res.refused) == REFUSAL_ROUNDS == len(calls) - 1
    assert res.K[0, 0] == len(res.used) == 15 - REFUSAL_ROUNDS
    assert calls[-1] == [int(v.name[1:]) for v, _ in res.used]
    for v, e in res.used:                          # each view with its own error
        assert e == (2.0 if v.name == "v3" else pytest.approx(0.1 + int(v.name[1:]) / 1000))


def test_a_refusal_below_ten_views_is_refused(monkeypatch):
    _fake_calibration(monkeypatch, [(0, 1), (2,)])
    with pytest.raises(InputError, match=r"only 9 usable board views \(need 10\)"):
        calibrate_intrinsics(_fake_views(12), (640, 480))


def test_a_tray_board_image_of_another_size_is_refused(tmp_path, repo_root, capsys):
    import cv2

    img = tmp_path / "on_tray.png"
    cv2.imwrite(str(img), np.full((240, 320, 3), 128, np.uint8))
    target = tmp_path / "cam.yaml"
    assert _cli("calibrate", "--camera", repo_root / "configs/camera/kinect_v1.yaml",
                "--board", repo_root / "configs/calibration/tray_board.yaml", "--tray-board", img,
                "--board-pose", -0.16, 0.45, 0, 0, "-o", target) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "on_tray.png" in err[0] and "--tray-board" in err[0]
    assert "320x240" in err[0] and "640x480" in err[0] and not target.exists()


@pytest.mark.parametrize("args, option", [
    (["--views", "x.png", "--board", "b.yaml", "--board-pose", 0, 0, 0, 0], "--board-pose"),
    (["--views", "x.png", "--board", "b.yaml", "--tilt-deg", 3], "--tilt-deg"),
    (["--views", "x.png", "--board", "b.yaml", "--fit-time-offset"], "--fit-time-offset"),
    (["--views", "x.png", "--board", "b.yaml", "--theta-free"], "--theta-free"),
    (["--views", "x.png", "--board", "b.yaml", "--time-offset", 0.2], "--time-offset"),
    (["--board-pose", 0, 0, 0, 0], "--board-pose"),
])
def test_options_of_a_pose_source_not_given_are_refused(args, option, tmp_path, repo_root, capsys):
    target = tmp_path / "cam.yaml"
    assert _cli("calibrate", "--camera", repo_root / "configs/camera/kinect_v1.yaml", *args, "-o", target) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and option in err[0] and not target.exists()


def test_a_pose_fit_cut_short_is_returned_with_a_warning(monkeypatch, kinect, geometry):
    """The least squares stopped after 3 evaluations from a camera file 2 deg and 1 cm off:
    the pose comes back marked not converged, with a warning saying it was written anyway."""
    from coretray_cli.vision import selfcal

    times = 0.2 + np.arange(60) / 10.0
    axes, beta, theta, phi_of_time = _synthetic_cones(kinect, geometry, times)
    T = np.asarray(kinect.world_from_camera, float).copy()
    T[:3, :3] = _rotvec_matrix(np.radians(2.0) * np.array([0.0, 0.6, 0.8])) @ T[:3, :3]
    T[:3, 3] += [0.01, 0.0, 0.0]
    wrong = PinholeCamera(kinect.model_copy(update={"world_from_camera": tuple(map(tuple, T.tolist()))}))
    full = selfcal.calibrate_pose(wrong, geometry, axes, beta, theta, times, phi_of_time)
    assert full.converged and full.warning is None
    least_squares = selfcal.least_squares
    monkeypatch.setattr(selfcal, "least_squares", lambda *a, **k: least_squares(*a, **{**k, "max_nfev": 3}))
    short = selfcal.calibrate_pose(wrong, geometry, axes, beta, theta, times, phi_of_time)
    assert not short.converged
    assert "without converging" in short.warning and "written anyway" in short.warning
