"""The camera's pose relative to the tilt axis from a run, without a board.

Over a run the ball's centre moves along its known path ``P_k = Rx(phi(t_k + dt)) p(theta_k)``
with phi from the hall log (its zero taken as known: from the ball alone a camera turned
about the tilt axis cannot be told from a hall offset). Each frame's outline gives, in the
camera frame and whatever the pose, the ray o_k through the ball's centre and the half-angle
beta_k of its silhouette cone. :func:`calibrate_pose` finds ``world_from_camera`` (and, if
asked, the clock offset dt) by least squares over all frames, theta_k of every frame an
unknown too, so that ``R^T (P_k - c)`` lies along o_k and subtends beta_k:

    residuals of frame k (px at the focal length f):
        f e1_k . a_k,  f e2_k . a_k      (a_k the unit ray to the predicted centre, e1, e2
                                          perpendicular to o_k: the angular miss)
        w_beta f (beta_k - asin(R_B / |R^T (P_k - c)|))   (only if w_beta > 0)

The pose's 1-sigma uncertainty comes from the Jacobian at the solution (the theta_k
eliminated), scaled by the residual's variance; outline errors correlated from frame to
frame make it optimistic, by about the square root of their correlation length in frames.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import lil_matrix

from coretray_cli.errors import InputError
from coretray_cli.vision.camera import PinholeCamera

#: Weight of a frame's apparent-size residual against its centre residuals (1). Zero: the
#: size carries the outline's edge bias (measured -0.2 px of radius on hostile footage, 0.5 %
#: of the depth) that the centres do not, and the path's known shape fixes the depth
#: without it (0.3 moved the pose 4 mm further from the truth on the 10 s test run).
BETA_WEIGHT = 0.0
#: Smallest span of theta over the frames used (rad): an arc much shorter than the
#: tray's is nearly straight and cannot fix the camera's position along it.
MIN_THETA_SPAN = np.radians(20.0)
#: Smallest tilt span (rad) to fit the clock offset: a steady tilt says nothing of time.
MIN_PHI_SPAN_FOR_TIME = np.radians(1.0)
#: A frame whose residual exceeds this many times the rms (1) is dropped and the fit
#: repeated once (a frame whose outline was wrong).
OUTLIER_FACTOR = 4.0
#: A fit stopped at its evaluation limit counts as converged if the Gauss-Newton step still
#: to take moves no pose unknown by more than this share (1) of its 1-sigma.
MAX_STEP_SIGMA = 0.1
#: Residual rows per frame: the two of the centre, and the size's when it carries weight (a
#: row of zeros would count as an observation in the residual's variance and rms).
_BLOCKS = 3 if BETA_WEIGHT else 2


@dataclass
class PoseFit:
    """world_from_camera (4x4) fitted over a run, its 1-sigma uncertainty (rotation deg
    about the world x, y, z axes; position mm, world), the clock offset (s; the given one
    if not fitted) and its sigma, the rms residual (px), the frames used, theta (rad)
    per frame used, and whether the least squares converged (if not, ``warning`` says so:
    the pose is returned anyway)."""

    world_from_camera: np.ndarray
    rotation_sigma_deg: np.ndarray
    position_sigma_mm: np.ndarray
    time_offset: float
    time_offset_sigma: float | None
    residual_rms_px: float
    frames: np.ndarray
    theta: np.ndarray
    converged: bool = True
    warning: str | None = None


def _rotvec_matrix(w: np.ndarray) -> np.ndarray:
    """Rotation matrix exp([w]x) of a rotation vector w (rad)."""
    a = float(np.linalg.norm(w))
    if a < 1e-15:
        return np.eye(3)
    k = w / a
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


def calibrate_pose(camera: PinholeCamera, geometry: Any, axes: np.ndarray, beta: np.ndarray,
                   theta0: np.ndarray, times: np.ndarray, phi_of_time, *, fit_time: bool = False,
                   time_offset: float = 0.0, source: str = "") -> PoseFit:
    """world_from_camera (and the clock offset) from a run's outlines.

    geometry : the :class:`~coretray_cli.tray.geometry.TrayGeometry` (the path p(theta), R_B).
    axes : (N,3) unit rays through the ball's centre, camera frame; beta : (N,) the
    silhouette half-angles (rad); theta0 : (N,) first guesses of theta (rad, e.g. tracked
    with the pose to refine); times : (N,) frame times on the hall clock (s, with
    ``time_offset`` already added); phi_of_time : hall-clock time (s) -> phi (rad).
    fit_time : fit the clock offset too; source : the run's file, named in errors. A run
    whose ball hardly moves carries no pose information: InputError. A fit that stops at its
    evaluation limit short of converging is returned with a warning (PoseFit.warning).
    """
    ok = np.isfinite(axes).all(axis=1) & np.isfinite(beta) & np.isfinite(theta0)
    idx = np.flatnonzero(ok)
    if len(idx) < 10 or np.ptp(theta0[idx]) < MIN_THETA_SPAN:
        span = np.degrees(np.ptp(theta0[idx])) if len(idx) else 0.0
        raise InputError(f"the ball hardly moves in this run ({len(idx)} frames with an outline, theta "
                         f"spans {span:.1f} deg, need {np.degrees(MIN_THETA_SPAN):.0f}): no pose information",
                         file=source or None)
    phi_span = float(np.ptp(phi_of_time(times[idx])))
    if fit_time and phi_span < MIN_PHI_SPAN_FOR_TIME:
        raise InputError(f"the tilt hardly changes in this run ({np.degrees(phi_span):.2f} deg): "
                         f"the clock offset cannot be fitted", file=source or None)
    def solve(frames: np.ndarray):
        return _solve_pose(camera, geometry, axes[frames], beta[frames], theta0[frames],
                           times[frames], phi_of_time, fit_time)

    sol, n_pose = solve(idx)
    res = sol.fun.reshape(_BLOCKS, -1)
    per_frame = np.sqrt((res ** 2).sum(axis=0))
    rms = float(np.sqrt(np.mean(sol.fun ** 2)))
    keep = per_frame <= OUTLIER_FACTOR * max(rms, 1e-9) * np.sqrt(_BLOCKS)
    if not keep.all():
        idx = idx[keep]
        sol, n_pose = solve(idx)
    x = sol.x
    R = _rotvec_matrix(x[:3]) @ camera.R
    c = camera.t + x[3:6]
    m, p = len(sol.fun), len(x)                 # only the rows that carry weight
    s2 = float(sol.fun @ sol.fun) / max(m - p, 1)
    J = sol.jac.toarray() if hasattr(sol.jac, "toarray") else np.asarray(sol.jac)
    H = J.T @ J
    try:
        H_inv = np.linalg.inv(H)
        cov = s2 * H_inv
    except np.linalg.LinAlgError:
        raise InputError("the run does not fix the camera's pose (singular normal equations)",
                         file=source or None) from None
    pose_cov = cov[:n_pose, :n_pose]
    if not np.all(np.isfinite(pose_cov)) or np.linalg.cond(H[:n_pose, :n_pose]) > 1e14:
        raise InputError("the run does not fix the camera's pose", file=source or None)
    converged, warning = True, None
    if sol.status == 0:                 # stopped at max_nfev: how far it still had to go
        step = -(H_inv @ (J.T @ sol.fun))[:n_pose]
        lag = float(np.max(np.abs(step) / np.maximum(np.sqrt(np.diag(pose_cov)), 1e-12)))
        if lag > MAX_STEP_SIGMA:
            converged = False
            warning = (f"the pose fit stopped after {sol.nfev} evaluations without converging (its "
                       f"next step {lag:.2g} sigma); the pose is written anyway, check it")
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, c
    return PoseFit(T, np.degrees(np.sqrt(np.diag(pose_cov[:3, :3]))), 1e3 * np.sqrt(np.diag(pose_cov[3:6, 3:6])),
                   time_offset + (float(x[6]) if fit_time else 0.0),
                   float(np.sqrt(pose_cov[6, 6])) if fit_time else None,
                   float(np.sqrt(np.mean(sol.fun ** 2))), idx, x[n_pose:], converged, warning)


def _solve_pose(camera: PinholeCamera, geometry: Any, axes: np.ndarray, beta: np.ndarray,
                theta0: np.ndarray, times: np.ndarray, phi_of_time, fit_time: bool):
    """The least-squares fit of :func:`calibrate_pose` over the given frames: the scipy
    result (x = rotation vector (rad, world), position change (m), [dt (s)], theta (rad)
    per frame) and the number of pose unknowns."""
    R0, c0 = camera.R.copy(), camera.t.copy()
    f = 0.5 * (camera.cfg.fx + camera.cfg.fy)
    R_B = float(geometry.cfg.ball.radius)
    o = axes / np.linalg.norm(axes, axis=1, keepdims=True)
    helper = np.where(np.abs(o[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    e1 = np.cross(o, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(o, e1)
    b_obs, t_obs = beta, times
    n = len(axes)
    n_pose = 7 if fit_time else 6

    def residuals(x: np.ndarray) -> np.ndarray:
        R = _rotvec_matrix(x[:3]) @ R0
        c = c0 + x[3:6]
        dt = x[6] if fit_time else 0.0
        th = x[n_pose:]
        P = geometry.ball_center_world(th, phi_of_time(t_obs + dt))
        X = (P - c) @ R
        dist = np.linalg.norm(X, axis=1)
        a = X / dist[:, None]
        rows = [f * np.einsum("ij,ij->i", e1, a), f * np.einsum("ij,ij->i", e2, a)]
        if _BLOCKS == 3:
            rows.append(BETA_WEIGHT * f * (b_obs - np.arcsin(np.clip(R_B / dist, 0.0, 1.0))))
        return np.concatenate(rows)

    sparsity = lil_matrix((_BLOCKS * n, n_pose + n), dtype=int)
    sparsity[:, :n_pose] = 1
    rows = np.arange(n)
    for block in range(_BLOCKS):
        sparsity[block * n + rows, n_pose + rows] = 1
    x0 = np.concatenate([np.zeros(n_pose), theta0])
    sol = least_squares(residuals, x0, jac_sparsity=sparsity, method="trf", x_scale="jac",
                        xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=200)
    return sol, n_pose


def rotation_angle_deg(Ra: np.ndarray, Rb: np.ndarray) -> float:
    """The angle (deg) of the rotation between two rotation matrices ``Ra`` and ``Rb`` (3x3)."""
    c = (np.trace(Ra.T @ Rb) - 1) / 2
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def run_pose_calibration(video, camera_cfg, tray_cfg, hall, time_offset: float, *,
                         fit_time: bool = False, progress=None) -> PoseFit:
    """The pose of the camera that filmed a run (video, hall log, tray, the camera file to
    refine): the outlines tracked (with the camera file's pose only to pick each outline's
    points), then :func:`calibrate_pose` on the frames with most of the outline seen.

    camera_cfg : the camera file to refine (its intrinsics kept); tray_cfg : the tray config;
    time_offset : hall-log time of frame 0 (s); fit_time : fit that offset too;
    ``progress(1)`` after each frame detected."""
    from coretray_cli.tray.geometry import TrayGeometry
    from coretray_cli.tray.tilt import read_tilt_log
    from coretray_cli.vision.geometry import BallPrior
    from coretray_cli.vision.search import detect_video
    from coretray_cli.vision.track import _theta_of_rays, check_tilt_coverage, fit_outlines, frame_times
    from coretray_cli.vision.video import probe_video

    info = probe_video(video)
    if not info.fps > 0:
        raise InputError("the video does not state its frame rate", file=video)
    log = read_tilt_log(hall, tray_cfg)
    t_log = np.asarray(log.t, float)
    check_tilt_coverage(t_log, time_offset, time_offset + (info.frame_count - 1) / info.fps, hall)
    tilt = log.smooth()

    def phi_of_time(t):
        return np.asarray(tilt.phi(np.clip(t, t_log[0], t_log[-1])), float)

    camera = PinholeCamera(camera_cfg)
    geometry = TrayGeometry(tray_cfg)
    prior = BallPrior(camera, geometry, phi_of_time, time_offset, info.fps)
    det = detect_video(video, camera, prior=prior, progress=progress, info=info)
    t = frame_times(det.n_frames, det.fps, time_offset)
    # first the free cones of each frame's robust circle (nothing of the pose used), then,
    # with the pose found, the outlines' points picked again by the ball of known radius
    fit = None
    for _ in range(POSE_ROUNDS):
        if fit is not None:
            camera = PinholeCamera(camera_cfg.model_copy(update={
                "world_from_camera": tuple(tuple(r) for r in fit.world_from_camera.tolist())}))
        # the frame times on the hall clock with the offset found so far, so that each round
        # fits only what is left of the offset (the times and the offset passed agree)
        offset = time_offset if fit is None else fit.time_offset
        t_round = t + (offset - time_offset)
        phi = phi_of_time(t_round)
        if fit is None:
            axes, beta = _circle_cones(camera, det)
        else:
            oc = fit_outlines(camera, geometry, det, phi)
            use = oc.seen & (oc.visible >= MIN_VISIBLE)
            axes, beta = np.where(use[:, None], oc.axis, np.nan), np.where(use, oc.beta, np.nan)
        theta0 = _theta_of_rays(camera, geometry, axes, phi).theta
        base = PinholeCamera(camera_cfg) if fit is None else camera
        fit = calibrate_pose(base, geometry, axes, beta, theta0, t_round, phi_of_time, fit_time=fit_time,
                             time_offset=offset, source=str(video))
    return fit


#: Rounds of the pose fit over a run (1): the first from the frames' free cones, the others
#: with the outline points picked again with the pose found.
POSE_ROUNDS = 3
#: Frames whose outline is seen over at least this share of its arc (1) enter the pose fit.
#: Under a lamp from the side a fully visible ball shows 0.7-0.9 of its arc (its dark limb
#: against a dark background is lost). Frames down to 0.65 doubled the frames used and the
#: pose error on the 10 s test run (their centres lean more with the light).
MIN_VISIBLE = 0.8


def _circle_cones(camera: PinholeCamera, det) -> tuple[np.ndarray, np.ndarray]:
    """Free silhouette cones (axes (N,3) camera frame, half-angles (N,) rad) of the points
    on each frame's robust circle, where at least MIN_VISIBLE of the rays have one."""
    from coretray_cli.vision.cone import fit_cones

    n = det.n_frames
    axes, beta = np.full((n, 3), np.nan), np.full(n, np.nan)
    cover = det.on_circle.mean(axis=1)
    idx = np.flatnonzero(cover >= MIN_VISIBLE)
    for k, cone in zip(idx, fit_cones(camera, [det.edges[k][det.on_circle[k]] for k in idx])):
        if cone is not None:
            axes[k], beta[k] = cone.axis, cone.half_angle
    return axes, beta
