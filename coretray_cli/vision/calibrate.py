"""Camera calibration from a board: intrinsics and distortion, and the pose from a board on the tray.

Intrinsics (fx, fy, cx, cy) and the distortion (k1, k2, p1, p2, k3) come from OpenCV's
``calibrateCameraExtended`` over the views of a board found in images or video frames
(:func:`collect_views`, :func:`calibrate_intrinsics`). A view whose reprojection error is
far above the others' (a blurred frame, a corner found wrongly) is refused with its error
and the camera calibrated again without it. The pose ``world_from_camera`` can come from a
ChArUco board laid on the tray at a stated pose (:func:`pose_from_board`): its corners in
the image give ``camera_from_board`` (PnP), the stated pose ``tray_from_board`` and the
tilt phi give ``world_from_board = Rx(phi) tray_from_board``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

import cv2
import numpy as np

from coretray_cli.errors import InputError
from coretray_cli.vision.board import Board, BoardView

#: Fewest accepted views for the intrinsics (1): OpenCV's fit has 9 intrinsic unknowns and
#: 6 per view; below ten views the principal point and k3 are poorly fixed.
MIN_VIEWS = 10
#: A view is refused if its rms reprojection error exceeds this multiple (1) of the median
#: view's ...
VIEW_RMS_FACTOR = 3.0
#: ... and this (px): sub-pixel corners of a sharp board reproject within ~0.2 px.
VIEW_RMS_FLOOR_PX = 0.5
#: Rounds of refusing views and calibrating again (1); views still above the limit after
#: the last are kept (and reported with their error).
REFUSAL_ROUNDS = 3
#: Image files read as single views (lower-case suffixes).
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


@dataclass
class Refusal:
    """A view not used, and why."""

    view: str
    reason: str


@dataclass
class IntrinsicsResult:
    """Intrinsics from board views: K (3x3, px), the distortion (k1, k2, p1, p2, k3), the
    overall rms reprojection error (px), their 1-sigma uncertainties (fx, fy, cx, cy, px),
    per-view rms (px) of the views used, and the views refused."""

    K: np.ndarray
    distortion: np.ndarray
    rms_px: float
    sigma: np.ndarray
    image_size: tuple[int, int]
    used: list[tuple[BoardView, float]] = field(default_factory=list)
    refused: list[Refusal] = field(default_factory=list)
    board: str = "board"


def _frames_of(path: Path, every: int) -> Iterable[tuple[str, np.ndarray]]:
    """(name, BGR image) of an image file, or of every ``every``-th frame of a video."""
    if path.suffix.lower() in IMAGE_SUFFIXES:
        img = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if img is None:
            raise InputError("cannot read the image", file=path)
        yield path.name, img
        return
    from coretray_cli.vision.video import open_video

    cap, _ = open_video(path)
    try:
        k = 0
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            if k % every == 0:
                yield f"{path.name}#{k}", frame
            k += 1
    finally:
        cap.release()


def collect_views(sources: list[Path], board: Board, every: int = 1,
                  progress: Callable[[int], None] | None = None
                  ) -> tuple[list[BoardView], list[Refusal], tuple[int, int]]:
    """The ``board``'s views in images and videos (every ``every``-th frame), the views
    refused with their reason, and the image size (w, h) px, which must be the same for all.

    sources : the image and video files; ``progress(1)`` after each image or frame."""
    views, refused, size = [], [], None
    for src in sources:
        src = Path(src)
        if not src.is_file():
            raise InputError("file not found", file=src)
        for name, img in _frames_of(src, every):
            h, w = img.shape[:2]
            if size is None:
                size = (w, h)
            elif size != (w, h):
                raise InputError(f"is {w}x{h} px, the first view {size[0]}x{size[1]} px", file=src)
            view, why = board.find(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), name)
            if view is None:
                refused.append(Refusal(name, why))
            else:
                views.append(view)
            if progress is not None:
                progress(1)
    if size is None:
        raise InputError("no images or frames in the calibration input", file=sources[0] if sources else None)
    return views, refused, size


def calibrate_intrinsics(views: list[BoardView], image_size: tuple[int, int],
                         refused: list[Refusal] | None = None, source: str | Path | None = None,
                         fit_k3: bool = False, board: str = "board") -> IntrinsicsResult:
    """Intrinsics and distortion of the camera that took the views (OpenCV), refusing views
    that reproject far worse than the others; fewer than MIN_VIEWS -> InputError.

    views : the boards found; image_size : (w, h) of the images (px); refused : views
    already refused (by :func:`collect_views`), kept in the result with those refused here;
    source : the file named in an error.
    board : its description, recorded with the result. fit_k3 : fit the sixth-order radial
    term k3 too. Off by default: it is fixed only by
    corners near the image corners, and from a dozen views it tends to bend the model there
    instead (OpenCV's advice for lenses that are not fish-eyes)."""
    refused = list(refused or [])
    use = list(views)
    rounds = 0
    while True:
        # calibrated again after every refusal: K, D and the per-view errors are those of the
        # views kept, however many rounds refused some
        if len(use) < MIN_VIEWS:
            why = "; ".join(sorted({r.reason.split(" (")[0] for r in refused})) or "none refused"
            raise InputError(f"only {len(use)} usable board views (need {MIN_VIEWS}); "
                             f"refused {len(refused)}: {why}", file=source)
        obj = [v.object_points.astype(np.float32) for v in use]
        img = [v.image_points.astype(np.float32) for v in use]
        flags = cv2.CALIB_USE_LU | (0 if fit_k3 else cv2.CALIB_FIX_K3)
        rms, K, D, _, _, sd_int, _, per_view = cv2.calibrateCameraExtended(
            obj, img, image_size, None, None, flags=flags,
            criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12))
        per_view = np.asarray(per_view, float).ravel()
        limit = max(VIEW_RMS_FLOOR_PX, VIEW_RMS_FACTOR * float(np.median(per_view)))
        bad = per_view > limit
        if not bad.any() or rounds == REFUSAL_ROUNDS:
            break
        for v, e in zip(use, per_view):
            if e > limit:
                refused.append(Refusal(v.name, f"reprojection error {e:.2f} px > {limit:.2f} px"))
        use = [v for v, b in zip(use, bad) if not b]
        rounds += 1
    sigma = np.asarray(sd_int, float).ravel()[:4]
    D = np.asarray(D, float).ravel()
    D5 = np.zeros(5)
    D5[:min(5, len(D))] = D[:5]
    return IntrinsicsResult(np.asarray(K, float), D5, float(rms), sigma, tuple(image_size),
                            list(zip(use, per_view.tolist())), refused, board)


@dataclass
class BoardPose:
    """world_from_camera (4x4) from a board on the tray, the rms reprojection error (px),
    the corners used, and the 1-sigma uncertainty of the rotation (deg about the world
    axes) and position (mm, world)."""

    world_from_camera: np.ndarray
    rms_px: float
    corners: int
    rotation_sigma_deg: np.ndarray
    position_sigma_mm: np.ndarray


def _pose_matrix(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, np.ravel(t)
    return T


def pose_from_board(K: np.ndarray, D: np.ndarray, view: BoardView, tray_from_board: np.ndarray,
                    phi: float) -> BoardPose:
    """world_from_camera of the camera (K px, distortion D) that sees the board ``view``
    lying at ``tray_from_board`` (4x4, m, tray frame) on the tray tilted by phi (rad)."""
    from coretray_cli.tray.geometry import rot_x

    obj = view.object_points.astype(np.float64)
    img = view.image_points.astype(np.float64)
    ok, rvec, tvec = cv2.solvePnP(obj, img, K, D, flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        raise InputError("the board's pose could not be solved (PnP)", field=view.name)
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, D, rvec, tvec)
    proj, J = cv2.projectPoints(obj, rvec, tvec, K, D)
    res = (proj.reshape(-1, 2) - img).ravel()
    dof = max(len(res) - 6, 1)
    s2 = float(res @ res) / dof
    Jp = J[:, :6]
    cov = s2 * np.linalg.inv(Jp.T @ Jp)                  # (rvec, tvec) of camera_from_board
    R_cb, _ = cv2.Rodrigues(rvec)
    camera_from_board = _pose_matrix(R_cb, tvec)
    world_from_board = _pose_matrix(rot_x(phi)[0], np.zeros(3)) @ np.asarray(tray_from_board, float)
    world_from_camera = world_from_board @ np.linalg.inv(camera_from_board)
    # first order: a small rotation d of the board in the camera frame turns the camera by
    # -R_wc d in the world; the camera's position in the board frame, -R_cb^T t, moves with
    # both the rotation and the translation (numerical Jacobian)
    R_wc = world_from_camera[:3, :3]
    rot_cov = R_wc @ cov[:3, :3] @ R_wc.T
    eps = 1e-6
    base = -(R_cb.T @ tvec.ravel())
    Jc = np.zeros((3, 6))
    for i in range(6):
        dr, dt = rvec.ravel().copy(), tvec.ravel().copy()
        (dr if i < 3 else dt)[i % 3] += eps
        Ri, _ = cv2.Rodrigues(dr)
        Jc[:, i] = (-(Ri.T @ dt) - base) / eps
    R_wb = world_from_board[:3, :3]
    pos_cov = R_wb @ Jc @ cov @ Jc.T @ R_wb.T
    return BoardPose(world_from_camera, float(np.sqrt(np.mean(res ** 2)) * np.sqrt(2)), len(obj),
                     np.degrees(np.sqrt(np.diag(rot_cov))), 1e3 * np.sqrt(np.diag(pos_cov)))


def _undistort(px: np.ndarray, K: np.ndarray, D: np.ndarray) -> np.ndarray:
    """Normalised coordinates (N,1,2) of pixels (N,1,2), iterated to 1e-12."""
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 60, 1e-12)
    if hasattr(cv2, "undistortPointsIter"):                       # OpenCV 4
        return cv2.undistortPointsIter(px, K, D, None, None, crit)
    return cv2.undistortPoints(px, K, D, criteria=crit)            # OpenCV 5


def _image_grid(image_size: tuple[int, int], step: int) -> np.ndarray:
    """Pixels (N,1,2) every ``step`` px over an image of ``image_size`` (w, h) px, its last
    row and column and so its four corners included."""
    w, h = image_size
    u = np.unique(np.r_[np.arange(0, w, step), w - 1])
    v = np.unique(np.r_[np.arange(0, h, step), h - 1])
    vv, uu = np.meshgrid(v, u, indexing="ij")
    return np.column_stack([uu.ravel(), vv.ravel()]).astype(np.float64).reshape(-1, 1, 2)


def mapping_error(K_true: np.ndarray, D_true: np.ndarray, K: np.ndarray, D: np.ndarray,
                  image_size: tuple[int, int], step: int = 8) -> float:
    """Largest distance (px) over the whole image between where the true camera and the
    calibrated one put the same viewing ray: the true pixel undistorted with the true model,
    distorted again with the calibrated one. Includes the errors of fx, fy, cx, cy.

    K_true, D_true : the true camera's K (3x3, px) and distortion (k1, k2, p1, p2, k3); K, D :
    the calibrated ones; image_size : (w, h) px; step : the grid's spacing (px; its last row
    and column are the image's)."""
    px = _image_grid(image_size, step)
    xn = _undistort(px, K_true, D_true)
    pts = np.concatenate([xn.reshape(-1, 2), np.ones((len(xn), 1))], axis=1)
    back, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K, D)
    return float(np.max(np.linalg.norm(back.reshape(-1, 2) - px.reshape(-1, 2), axis=1)))


def distortion_errors(K_true: np.ndarray, D_true: np.ndarray, D: np.ndarray,
                      image_size: tuple[int, int], step: int = 8) -> np.ndarray:
    """The distortion model D's error (px at the true focal length) at every pixel of a grid
    over the whole image (N,): D and the true D_true applied to the same undistorted
    normalised coordinates (those of the true camera's pixels), the distortion alone, apart
    from errors of the focal length and principal point (see :func:`mapping_error`).

    K_true : the true K (3x3, px); D, D_true : (k1, k2, p1, p2, k3); image_size : (w, h) px;
    step : the grid's spacing (px; its last row and column are the image's)."""
    px = _image_grid(image_size, step)
    xn = _undistort(px, K_true, D_true).reshape(-1, 2)
    pts = np.concatenate([xn, np.ones((len(xn), 1))], axis=1)
    a, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K_true, D_true)
    b, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K_true, D)
    return np.linalg.norm(a.reshape(-1, 2) - b.reshape(-1, 2), axis=1)


def distortion_error(K_true: np.ndarray, D_true: np.ndarray, D: np.ndarray,
                     image_size: tuple[int, int], step: int = 8) -> float:
    """The largest of :func:`distortion_errors` (px) over the whole image, its corners
    included: how far the calibrated distortion D puts any pixel from where the true one
    D_true does.

    K_true : the true K (3x3, px); D, D_true : (k1, k2, p1, p2, k3); image_size : (w, h) px;
    step : the grid's spacing (px)."""
    return float(np.max(distortion_errors(K_true, D_true, D, image_size, step)))


def undistortion_error(K_true: np.ndarray, D_true: np.ndarray, K: np.ndarray, D: np.ndarray,
                       image_size: tuple[int, int], step: int = 8) -> float:
    """Largest difference (px) over the whole image between the undistortion maps of the
    true and the calibrated camera, each with its own K (what ``cv2.undistort(image, K, D)``
    does to a pixel): the displacement ``K undistort(p) - p`` of every pixel p compared. The
    distortion seen through each camera's own principal point and focal length, so an error
    of cx, cy shows here as much as the gradient of the distortion there.

    K_true, D_true : the true camera's K (3x3, px) and (k1, k2, p1, p2, k3); K, D : the
    calibrated ones; image_size : (w, h) px; step : the grid's spacing (px)."""
    px = _image_grid(image_size, step)

    def undistorted(K_, D_):
        xn = _undistort(px, K_, D_).reshape(-1, 2)
        return xn * [K_[0, 0], K_[1, 1]] + [K_[0, 2], K_[1, 2]]

    return float(np.max(np.linalg.norm(undistorted(K, D) - undistorted(K_true, D_true), axis=1)))


def tray_from_board(x: float, y: float, z: float, yaw_deg: float) -> np.ndarray:
    """The pose (4x4) of a board lying printed face up on the tray: its origin (the outer
    corner of its first square) at (x, y, z) m in the tray frame, its x axis turned by
    yaw_deg from the tray's x axis about the tray normal; its z axis (into the board)
    points down the tray normal."""
    a = np.radians(yaw_deg)
    Rz = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    T = np.eye(4)
    T[:3, :3] = Rz @ np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = (x, y, z)
    return T


def calibrated_camera(base, *, intrinsics: IntrinsicsResult | None = None,
                      world_from_camera: np.ndarray | None = None, pose_record=None):
    """The camera config ``base`` with what was calibrated replaced, at the current schema
    version, with its ``calibration`` record.

    intrinsics : the new intrinsics and distortion (also drops the old pose unless
    ``world_from_camera`` is given); world_from_camera : the new pose (4x4, m);
    pose_record : the :class:`~coretray_cli.config.camera.PoseRecord` of that pose."""
    import datetime as _dt

    from coretray_cli import __version__
    from coretray_cli.config.camera import (CAMERA_SCHEMA_VERSION, CalibrationRecord, CameraConfig,
                                            IntrinsicsRecord, ViewRecord)

    data = base.model_dump(mode="json")
    old = base.calibration
    rec = {"coretray_version": __version__,
           "created": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat(),
           "intrinsics": old.intrinsics.model_dump(mode="json") if old and old.intrinsics else None,
           "pose": old.pose.model_dump(mode="json") if old and old.pose else None}
    if intrinsics is not None:
        K, D = intrinsics.K, intrinsics.distortion
        w, h = intrinsics.image_size
        data.update(width=int(w), height=int(h), fx=float(K[0, 0]), fy=float(K[1, 1]),
                    cx=float(K[0, 2]), cy=float(K[1, 2]),
                    distortion=dict(zip(("k1", "k2", "p1", "p2", "k3"), map(float, D))))
        views = [ViewRecord(view=v.name, corners=len(v.object_points), rms_px=round(float(e), 4))
                 for v, e in intrinsics.used]
        views += [ViewRecord(view=r.view, refused=r.reason) for r in intrinsics.refused]
        rec["intrinsics"] = IntrinsicsRecord(
            board=intrinsics.board, rms_px=round(intrinsics.rms_px, 4),
            fx_sigma=float(intrinsics.sigma[0]), fy_sigma=float(intrinsics.sigma[1]),
            cx_sigma=float(intrinsics.sigma[2]), cy_sigma=float(intrinsics.sigma[3]),
            views=views).model_dump(mode="json")
        if world_from_camera is None:
            rec["pose"] = None            # a pose measured with other intrinsics no longer holds
    if world_from_camera is not None:
        T = np.asarray(world_from_camera, float)
        data["world_from_camera"] = [[round(float(v), 9) for v in row] for row in T]
        rec["pose"] = pose_record.model_dump(mode="json") if pose_record is not None else None
    data["schema_version"] = CAMERA_SCHEMA_VERSION
    data["calibration"] = CalibrationRecord.model_validate(rec).model_dump(mode="json")
    return CameraConfig.model_validate(data)


def write_camera_yaml(path: str | Path, cfg, header: str = "") -> None:
    """Write a camera config ``cfg`` as YAML to ``path`` after ``header``, atomically (a temporary
    file renamed over the target)."""
    import yaml

    from coretray_cli.io.atomic import write_text_atomic

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = header + yaml.safe_dump(cfg.model_dump(mode="json", exclude_none=True), sort_keys=False)
    write_text_atomic(path, text)
