"""The camera's pose relative to the tilt axis from a run, without a board.

Over a run the ball's centre moves along its known path ``P_k = Rx(phi(t_k + dt)) p(theta_k)``
with phi from the hall log (its zero taken as known: from the ball alone a camera turned
about the tilt axis cannot be told from a hall offset). Each frame's outline gives, in the
camera frame, the ray o_k through the ball's centre and the half-angle beta_k of its
silhouette cone. :func:`calibrate_pose` finds ``world_from_camera`` (and, if asked, the
clock offset dt) by least squares over all frames, theta_k of every frame an unknown too,
so that ``R^T (P_k - c)`` lies along o_k and subtends beta_k:

    residuals of frame k (px at the focal length f):
        f e1_k . a_k,  f e2_k . a_k      (a_k the unit ray to the predicted centre, e1, e2
                                          perpendicular to o_k: the angular miss)
        w_beta (f (beta_k - asin(R_B / |R^T (P_k - c)|)) - b)   (b an offset common to
                                          all frames, fitted: edge finding shrinks outlines)

With theta_k free per frame the fit has a weak direction: a turn of the camera about the
tray's normal looks like a shift of theta (the path is a circle about that normal), told
apart only by the tilt's swing, and outline errors that vary along the path move the pose
along it. The ball does not choose theta frame by frame, though: it rolls under gravity as
the tray's equation of motion says. With a :class:`~coretray_cli.vision.motion.MotionPrior`
each frame also has a row for that equation (Numerov's second difference of theta against
the model's acceleration at the hall's phi, phi', phi'', a stated sigma), which ties theta's
zero to gravity's down through the hall's phi and removes the weak direction; frames without
an outline between observed ones get a theta unknown carried by those rows alone. This goes
beyond theta as a free nuisance per frame: it trusts the tray model (docs/model.md, the tray
config's rolling resistance c) to within the sigma, and frames near a tray end (impacts,
rest) carry no row.

The centres o_k are those of the ball of known radius on the plane of centres seen from the
pose found so far (after the first round): a free cone's centre leans with its radius
towards the lit side when the dark limb's outline is lost or biased, and that lean varies
along the path.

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

#: Weight of a frame's apparent-size residual against its centre residuals (1). The size
#: says how far the ball is; its rows carry an offset common to all frames, fitted (px of
#: radius: edge finding shrinks an outline, by 0.18-0.25 px on the hostile swing). Without
#: the offset the size's bias moved the pose 4 mm further off (weight 0.3, the old 10 s test
#: run). With it, on the 10 s hostile swing: 0 left the pose 2.1 and 2.6 mm off on seeds 7
#: and 11, 0.15 1.8 and 2.2 mm, 0.3 1.2 and 0.9 mm, 0.5 2.1 and 1.4 mm, 1.0 8 and 6 mm: the
#: sizes' own errors (0.18 px rms, which alone would weigh them 0.6) vary along the path and
#: pull the pose the other way from the centres'. 0.3 was then checked on six other renders.
BETA_WEIGHT = 0.3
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
#: Centre rows per frame (the size's row, when it carries weight, follows them all; a row of
#: zeros would count as an observation in the residual's variance and rms).
_BLOCKS = 2


@dataclass
class PoseFit:
    """world_from_camera (4x4) fitted over a run, its 1-sigma uncertainty (rotation deg
    about the world x, y, z axes; position mm, world), the clock offset (s; the given one
    if not fitted) and its sigma, the rms residual (px), the frames used, theta (rad)
    per frame used, and whether the least squares converged (if not, ``warning`` says so:
    the pose is returned anyway); the outlines' size offset (px of radius, None if the size
    carries no weight)."""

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
    size_offset_px: float | None = None


def _rotvec_matrix(w: np.ndarray) -> np.ndarray:
    """Rotation matrix exp([w]x) of a rotation vector w (rad)."""
    a = float(np.linalg.norm(w))
    if a < 1e-15:
        return np.eye(3)
    k = w / a
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


@dataclass
class _Layout:
    """Which frames the fit's unknowns and rows belong to: ``frames`` (n,) the frame numbers
    with a theta unknown, ``observed`` (n_obs,) the positions in it of the frames with an
    outline, ``eom`` (n_eom,) those with an equation-of-motion row (their neighbours at
    the two positions before and after)."""

    frames: np.ndarray
    observed: np.ndarray
    eom: np.ndarray


def _layout(idx: np.ndarray, theta0: np.ndarray, geometry: Any, motion) -> _Layout:
    """The fit's layout over the observed frames ``idx``: theta only of those without a
    motion prior; with one, of every frame of each stretch (gaps filled,
    :func:`~coretray_cli.vision.motion.frame_stretches`) and a row at each stretch's
    interior frames away from the tray's ends (judged by theta0 interpolated, rad)."""
    if motion is None:
        return _Layout(idx, np.arange(len(idx)), np.zeros(0, int))
    from coretray_cli.vision.motion import END_MARGIN, frame_stretches

    parts = frame_stretches(idx)
    frames = np.concatenate(parts + [np.zeros(0, int)]).astype(int)
    frames = np.union1d(frames, idx)
    observed = np.searchsorted(frames, idx)
    guess = np.interp(frames, idx, theta0[idx])
    lo, hi = geometry.theta_limits
    inside = (guess > lo + END_MARGIN) & (guess < hi - END_MARGIN)
    eom = []
    for part in parts:
        pos = np.searchsorted(frames, part[2:-2])
        eom.append(pos[np.all([inside[pos + j] for j in range(-2, 3)], axis=0)])
    return _Layout(frames, observed, np.concatenate(eom + [np.zeros(0, int)]).astype(int))


def calibrate_pose(camera: PinholeCamera, geometry: Any, axes: np.ndarray, beta: np.ndarray,
                   theta0: np.ndarray, times: np.ndarray, phi_of_time, *, fit_time: bool = False,
                   time_offset: float = 0.0, source: str = "", motion=None) -> PoseFit:
    """world_from_camera (and the clock offset) from a run's outlines.

    geometry : the :class:`~coretray_cli.tray.geometry.TrayGeometry` (the path p(theta), R_B).
    axes : (N,3) unit rays through the ball's centre, camera frame; beta : (N,) the
    silhouette half-angles (rad); theta0 : (N,) first guesses of theta (rad, e.g. tracked
    with the pose to refine); times : (N,) frame times on the hall clock (s, with
    ``time_offset`` already added); phi_of_time : hall-clock time (s) -> phi (rad).
    fit_time : fit the clock offset too; source : the run's file, named in errors.
    motion : a :class:`~coretray_cli.vision.motion.MotionPrior` (the N frames then
    consecutive): theta of every frame also follows the tray's equation of motion, softly,
    and frames without an outline between observed ones get a theta carried by it; None:
    theta of each frame observed is free. A run whose ball hardly moves carries no pose
    information: InputError. A fit that stops at its evaluation limit short of converging
    is returned with a warning (PoseFit.warning).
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
        lay = _layout(frames, theta0, geometry, motion)
        guess = np.interp(lay.frames, frames, theta0[frames])
        sol, n_pose = _solve_pose(camera, geometry, axes[frames], beta[frames], guess, times[lay.frames],
                                  phi_of_time, fit_time, motion=motion, observed=lay.observed, eom=lay.eom)
        return sol, n_pose, lay

    sol, n_pose, lay = solve(idx)
    n_img = _BLOCKS * len(idx)
    res = sol.fun[:n_img].reshape(_BLOCKS, -1)
    per_frame = np.sqrt((res ** 2).sum(axis=0))
    rms = float(np.sqrt(np.mean(sol.fun[:n_img] ** 2)))
    keep = per_frame <= OUTLIER_FACTOR * max(rms, 1e-9) * np.sqrt(_BLOCKS)
    if not keep.all():
        idx = idx[keep]
        sol, n_pose, lay = solve(idx)
        n_img = _BLOCKS * len(idx)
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
                   float(np.sqrt(np.mean(sol.fun[:n_img] ** 2))), idx, x[n_pose:][lay.observed],
                   converged, warning, float(x[n_pose - 1]) if BETA_WEIGHT else None)


def _solve_pose(camera: PinholeCamera, geometry: Any, axes: np.ndarray, beta: np.ndarray,
                theta0: np.ndarray, times: np.ndarray, phi_of_time, fit_time: bool, *, motion=None,
                observed: np.ndarray | None = None, eom: np.ndarray | None = None):
    """The least-squares fit of :func:`calibrate_pose`: the scipy result (x = rotation
    vector (rad, world), position change (m), [dt (s)], [the size offset (px), if
    BETA_WEIGHT], theta (rad) per frame of theta0 and times) and the number of unknowns
    before theta's. axes, beta are those of the frames at the
    positions ``observed`` of theta0 (default all); ``eom`` the positions with a row of
    ``motion``'s (default none)."""
    R0, c0 = camera.R.copy(), camera.t.copy()
    f = 0.5 * (camera.cfg.fx + camera.cfg.fy)
    R_B = float(geometry.cfg.ball.radius)
    o = axes / np.linalg.norm(axes, axis=1, keepdims=True)
    helper = np.where(np.abs(o[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    e1 = np.cross(o, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(o, e1)
    n = len(theta0)
    obs = np.arange(n) if observed is None else np.asarray(observed, int)
    eom = np.zeros(0, int) if eom is None or motion is None else np.asarray(eom, int)
    b_obs, t_obs = beta, times[obs]
    n_pose = (7 if fit_time else 6) + (1 if BETA_WEIGHT else 0)     # ... and the size offset

    def residuals(x: np.ndarray) -> np.ndarray:
        R = _rotvec_matrix(x[:3]) @ R0
        c = c0 + x[3:6]
        dt = x[6] if fit_time else 0.0
        th = x[n_pose:]
        P = geometry.ball_center_world(th[obs], phi_of_time(t_obs + dt))
        X = (P - c) @ R
        dist = np.linalg.norm(X, axis=1)
        a = X / dist[:, None]
        rows = [f * np.einsum("ij,ij->i", e1, a), f * np.einsum("ij,ij->i", e2, a)]
        if BETA_WEIGHT:
            rows.append(BETA_WEIGHT * (f * (b_obs - np.arcsin(np.clip(R_B / dist, 0.0, 1.0))) - x[n_pose - 1]))
        if len(eom):
            rows.append(motion.rows(th[eom + np.arange(-2, 3)[:, None]], times[eom] + dt))
        return np.concatenate(rows)

    n_obs = len(obs)
    nb = _BLOCKS + (1 if BETA_WEIGHT else 0)
    sparsity = lil_matrix((nb * n_obs + len(eom), n_pose + n), dtype=int)
    sparsity[:nb * n_obs, :n_pose] = 1
    rows = np.arange(n_obs)
    for block in range(nb):
        sparsity[block * n_obs + rows, n_pose + obs] = 1
    if len(eom):
        r = nb * n_obs + np.arange(len(eom))
        for shift in range(-2, 3):
            sparsity[r, n_pose + eom + shift] = 1
        if fit_time:
            sparsity[r, 6] = 1
    x0 = np.concatenate([np.zeros(n_pose), theta0])
    # the pose's unknowns each perturbed alone, theta's together every THETA_STRIDE frames
    groups = np.concatenate([np.arange(n_pose), n_pose + np.arange(n) % THETA_STRIDE])
    pattern = sparsity.tocsc()
    sol = least_squares(residuals, x0, jac=lambda x: _grouped_jacobian(residuals, x, pattern, groups),
                        method="trf", tr_solver="exact", x_scale="jac",
                        xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=200)
    return sol, n_pose


#: Columns of theta perturbed together in the Jacobian's differences (1): a frame's rows
#: depend on its own theta and, through the equation of motion, on two frames either side.
THETA_STRIDE = 5


def _grouped_jacobian(fun, x: np.ndarray, pattern, groups: np.ndarray) -> np.ndarray:
    """Forward-difference Jacobian (dense) of ``fun`` at x whose nonzeros lie in
    ``pattern`` (sparse, rows x unknowns), the unknowns of one group (``groups``, ints)
    perturbed at once: no two of a group may share a row."""
    f0 = fun(x)
    J = np.zeros((len(f0), len(x)))
    step = np.sqrt(np.finfo(float).eps) * np.maximum(1.0, np.abs(x))
    for g in np.unique(groups):
        cols = np.flatnonzero(groups == g)
        xp = x.copy()
        xp[cols] += step[cols]
        diff = fun(xp) - f0
        for j in cols:
            rows = pattern.indices[pattern.indptr[j]:pattern.indptr[j + 1]]
            J[rows, j] = diff[rows] / step[j]
    return J


def rotation_angle_deg(Ra: np.ndarray, Rb: np.ndarray) -> float:
    """The angle (deg) of the rotation between two rotation matrices ``Ra`` and ``Rb`` (3x3).

    Their product is first made orthonormal (a pose written to 6 digits is not, and the
    arccos of its trace alone reads 0.04 deg for a matrix against itself) and the angle taken
    as atan2 of its skew and symmetric parts, well conditioned near zero."""
    U, _, Vt = np.linalg.svd(Ra.T @ Rb)
    M = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    s = 0.5 * np.linalg.norm([M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]])
    return float(np.degrees(np.arctan2(s, 0.5 * (np.trace(M) - 1))))


def run_pose_calibration(video, camera_cfg, tray_cfg, hall, time_offset: float, *,
                         fit_time: bool = False, motion: bool = True, progress=None) -> PoseFit:
    """The pose of the camera that filmed a run (video, hall log, tray, the camera file to
    refine): the outlines tracked (with the camera file's pose only to pick each outline's
    points), then :func:`pose_from_outlines`.

    camera_cfg : the camera file to refine (its intrinsics kept); tray_cfg : the tray config;
    time_offset : hall-log time of frame 0 (s); fit_time : fit that offset too; motion :
    theta per frame also follows the tray's equation of motion (see :func:`pose_from_outlines`);
    ``progress(1)`` after each frame detected."""
    from coretray_cli.tray.geometry import TrayGeometry
    from coretray_cli.tray.tilt import read_tilt_log
    from coretray_cli.vision.geometry import BallPrior
    from coretray_cli.vision.search import detect_video
    from coretray_cli.vision.track import check_tilt_coverage
    from coretray_cli.vision.video import probe_video

    info = probe_video(video)
    if not info.fps > 0:
        raise InputError("the video does not state its frame rate", file=video)
    log = read_tilt_log(hall, tray_cfg)
    t_log = np.asarray(log.t, float)
    check_tilt_coverage(t_log, time_offset, time_offset + (info.frame_count - 1) / info.fps, hall)
    tilt = log.smooth()
    t_range = (float(t_log[0]), float(t_log[-1]))

    def phi_of_time(t):
        return np.asarray(tilt.phi(np.clip(t, *t_range)), float)

    geometry = TrayGeometry(tray_cfg)
    prior = BallPrior(PinholeCamera(camera_cfg), geometry, phi_of_time, time_offset, info.fps)
    det = detect_video(video, PinholeCamera(camera_cfg), prior=prior, progress=progress, info=info)
    return pose_from_outlines(det, camera_cfg, tray_cfg, tilt, t_range, time_offset, fit_time=fit_time,
                              motion=motion, source=str(video))


def pose_from_outlines(det, camera_cfg, tray_cfg, tilt, t_range: tuple[float, float], time_offset: float, *,
                       fit_time: bool = False, motion: bool = True, source: str = "") -> PoseFit:
    """The pose from a run's detected outlines ``det`` (:func:`~coretray_cli.vision.search.detect_video`):
    :func:`calibrate_pose` on the frames with most of the outline seen, first with the free
    cones of each frame's robust circle (nothing of the pose used), then POSE_ROUNDS - 1
    times with the outline points picked again by the ball of known radius seen from the
    pose found.

    camera_cfg : the camera file to refine; tray_cfg : the tray config; tilt : the smoothed
    hall log (phi, phi_dot, phi_ddot of hall time, rad); t_range : the log's first and last
    time (s); time_offset : hall time of frame 0 (s); fit_time : fit that offset too;
    motion : theta per frame also follows the tray's equation of motion, with the tray
    config's rolling resistance c (:class:`~coretray_cli.vision.motion.MotionPrior`);
    source : the run's file, named in errors."""
    from coretray_cli.tray.dynamics import tray_dynamics
    from coretray_cli.tray.geometry import TrayGeometry
    from coretray_cli.vision.motion import MotionPrior
    from coretray_cli.vision.track import _theta_of_rays, fit_outlines, frame_times

    def phi_of_time(t):
        return np.asarray(tilt.phi(np.clip(t, *t_range)), float)

    geometry = TrayGeometry(tray_cfg)
    prior = (MotionPrior(tray_dynamics(tray_cfg), tilt, t_range, float(tray_cfg.damping.c), 1.0 / det.fps)
             if motion else None)
    camera = PinholeCamera(camera_cfg)
    t = frame_times(det.n_frames, det.fps, time_offset)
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
            use = oc.seen & (oc.visible >= (MIN_VISIBLE_MOTION if motion else MIN_VISIBLE))
            axes, beta = np.where(use[:, None], oc.plane.axis, np.nan), np.where(use, oc.beta, np.nan)
        theta0 = _theta_of_rays(camera, geometry, axes, phi).theta
        fit = calibrate_pose(camera, geometry, axes, beta, theta0, t_round, phi_of_time, fit_time=fit_time,
                             time_offset=offset, source=source, motion=prior)
    return fit


#: Rounds of the pose fit over a run (1): the first from the frames' free cones, the others
#: with the outline points picked again, and the centres of the ball of known radius found,
#: with the pose found.
POSE_ROUNDS = 3
#: Frames whose outline is seen over at least this share of its arc (1) enter the pose fit.
#: Under a lamp from the side a fully visible ball shows 0.7-0.9 of its arc (its dark limb
#: against a dark background is lost). Frames down to 0.65 doubled the frames used and the
#: pose error on the 10 s test run (their centres lean more with the light).
MIN_VISIBLE = 0.8
#: The same with the equation of motion, theta no longer free per frame: more frames cover
#: more of the path (under the side lamp the frames above 0.8 lie mostly on one side of it).
#: On two 10 s hostile swings 0.6 left the pose 0.15 and 0.15 deg, 2.1 and 2.4 mm off, 0.8
#: 0.24 and 0.18 deg, 3.3 and 3.0 mm.
MIN_VISIBLE_MOTION = 0.6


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
