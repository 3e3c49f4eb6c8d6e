"""Calibration boards: their corners, their printed pattern, and finding them in an image.

Checkerboards are found by OpenCV's ``findChessboardCornersSB`` (whole board, sub-pixel
corners); ChArUco boards by ``aruco.CharucoDetector`` (any part with enough markers, each
corner named by its id), their corners then refined to saddle points (:func:`refine_saddles`).
Calibration views for ``synth --board`` are laid out by a plan (:func:`planned_board_poses`)
or drawn at random (:func:`random_board_poses`). See :mod:`coretray_cli.config.board` for the board frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from coretray_cli.config.board import BoardConfig

#: Fewest corners of one view used for calibration (1): six points fix a view's pose
#: (six unknowns) with margin for the intrinsics.
MIN_VIEW_CORNERS = 6
#: Whole markers next to a ChArUco corner for it to be found (1; OpenCV's default 2). With
#: one, a board running out of the frame gives corners up to a few pixels from the image's
#: border (the corner's inner marker in view, its outer one cut off) instead of a square
#: away; each is still refined to its saddle point (SADDLE_STEP_PX). From 15 rendered
#: views the distortion's worst error over the image, at most over seeds 3-10, fell from
#: 0.18 to 0.08 px with the plan below, and from 0.58 to 0.28 px with a 10x7 board and the
#: earlier plan.
CHARUCO_MIN_MARKERS = 1
#: Texels of the rendered pattern per square (1): several per image pixel at any distance
#: a board is filmed from.
TEXELS_PER_SQUARE = 96
#: White paper around the printed pattern, in squares (1).
MARGIN_SQUARES = 0.75
#: The saddle-point refinement of ChArUco corners: the image smoothed by a Gaussian of
#: SADDLE_SIGMA_PX, a quadratic surface fitted over (2 SADDLE_HALF_PX + 1)^2 pixels around
#: each corner (weighted by a Gaussian of SADDLE_HALF_PX / 1.5), its saddle the corner;
#: repeated from the new position up to SADDLE_ITERATIONS times, until it moves less than
#: SADDLE_TOLERANCE_PX. A corner whose saddle lies more than SADDLE_STEP_PX from where the
#: detector put it is dropped: the saddle it walked to is another one (a marker's corner).
SADDLE_SIGMA_PX = 1.2
SADDLE_HALF_PX = 3
SADDLE_ITERATIONS = 5
SADDLE_TOLERANCE_PX = 1e-3
SADDLE_STEP_PX = 1.5


def _saddle_fit_matrix(half: int) -> np.ndarray:
    """The weighted least-squares solver (6, (2 half + 1)^2) of a quadratic surface
    a x^2 + b x y + c y^2 + d x + e y + f over the pixels within ``half`` px of a centre
    pixel (x, y px from it), the weights folded in: coefficients = M @ intensities."""
    yy, xx = np.mgrid[-half:half + 1, -half:half + 1].astype(float)
    x, y = xx.ravel(), yy.ravel()
    w = np.exp(-(x ** 2 + y ** 2) / (2 * (half / 1.5) ** 2))
    A = np.column_stack([x * x, x * y, y * y, x, y, np.ones_like(x)])
    return np.linalg.pinv(A * w[:, None]) * w[None, :]


def refine_saddles(gray: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Chessboard corners ``points`` (K,2, px) of the grey image ``gray`` (H,W) moved to the
    saddle point of the smoothed intensity near each (see SADDLE_SIGMA_PX), and which were
    found (K, bool): a corner too near the image's border or without a saddle close by is
    not. OpenCV's ``cornerSubPix`` (what the ChArUco detector uses) is pulled by the marker
    edges inside its window and by the edges' curvature; on rendered views this halves
    the corners' median error (0.15 -> 0.07 px)."""
    g = cv2.GaussianBlur(np.asarray(gray, np.float64), (0, 0), SADDLE_SIGMA_PX)
    h = SADDLE_HALF_PX
    M = _saddle_fit_matrix(h)
    out = np.asarray(points, float).copy()
    ok = np.zeros(len(out), bool)
    for k, q in enumerate(out):
        start = q.copy()
        for _ in range(SADDLE_ITERATIONS):
            cx, cy = int(round(q[0])), int(round(q[1]))
            if cx < h or cy < h or cx + h >= g.shape[1] or cy + h >= g.shape[0]:
                ok[k] = False
                break
            a, b, c, d, e, _ = M @ g[cy - h:cy + h + 1, cx - h:cx + h + 1].ravel()
            H = np.array([[2 * a, b], [b, 2 * c]])
            if np.linalg.det(H) >= 0:               # not a saddle
                ok[k] = False
                break
            step = np.linalg.solve(H, [-d, -e])
            new = np.array([cx + step[0], cy + step[1]])
            if np.abs(new - start).max() > SADDLE_STEP_PX:
                ok[k] = False
                break
            moved = float(np.linalg.norm(new - q))
            q, ok[k] = new, True
            if moved < SADDLE_TOLERANCE_PX:
                break
        out[k] = q
    return out, ok


@dataclass
class BoardView:
    """A board found in one image: its corners in the image (K,2, px) and on the board
    (K,3, m), and the view's name."""

    name: str
    image_points: np.ndarray
    object_points: np.ndarray


class Board:
    """A :class:`~coretray_cli.config.board.BoardConfig` ``cfg`` as OpenCV sees it."""

    def __init__(self, cfg: BoardConfig):
        self.cfg = cfg
        s = cfg.square
        if cfg.kind == "charuco":
            self._dict = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, cfg.dictionary))
            self._board = cv2.aruco.CharucoBoard((cfg.columns, cfg.rows), s, cfg.marker, self._dict)
            # markers of 15-25 px blurred by the lens and the demosaicing: read the bits away
            # from the cell borders and allow their full error correction (measured on a
            # rendered board on the tray: 24 corners found instead of 5)
            params = cv2.aruco.DetectorParameters()
            params.perspectiveRemovePixelPerCell = 8
            params.perspectiveRemoveIgnoredMarginPerCell = 0.3
            params.errorCorrectionRate = 0.8
            charuco = cv2.aruco.CharucoParameters()
            charuco.minMarkers = CHARUCO_MIN_MARKERS
            self._detector = cv2.aruco.CharucoDetector(self._board, charuco, params)
            self.corners = np.asarray(self._board.getChessboardCorners(), float).reshape(-1, 3)
        else:
            self.pattern = (cfg.columns - 1, cfg.rows - 1)
            j, i = np.mgrid[1:cfg.rows, 1:cfg.columns]
            self.corners = np.column_stack([i.ravel() * s, j.ravel() * s, np.zeros(i.size)])

    @property
    def size(self) -> tuple[float, float]:
        """The pattern's width and height (m)."""
        return self.cfg.columns * self.cfg.square, self.cfg.rows * self.cfg.square

    def texture(self) -> tuple[np.ndarray, tuple[float, float, float, float]]:
        """The printed sheet as reflectance (0 ink .. 1 paper) and the extent it covers on
        the board, (x0, y0, x1, y1) m (the pattern and its white margin)."""
        cfg, n = self.cfg, TEXELS_PER_SQUARE
        w, h = cfg.columns * n, cfg.rows * n
        if cfg.kind == "charuco":
            img = self._board.generateImage((w, h), marginSize=0, borderBits=1)
        else:
            jj, ii = np.mgrid[0:h, 0:w] // n
            img = np.where((ii + jj) % 2 == 0, 0, 255).astype(np.uint8)
        m = int(round(MARGIN_SQUARES * n))
        img = cv2.copyMakeBorder(img, m, m, m, m, cv2.BORDER_CONSTANT, value=255)
        ms = m / n * cfg.square
        W, H = self.size
        return img.astype(np.float32) / 255.0, (-ms, -ms, W + ms, H + ms)

    def find(self, gray: np.ndarray, name: str = "") -> tuple[BoardView | None, str]:
        """The board in a grey image ``gray`` (H,W, uint8), or None and why not; ``name``
        names the view (recorded in it)."""
        if self.cfg.kind == "charuco":
            corners, ids, _, markers = self._detector.detectBoard(gray)
            if ids is None or len(ids) == 0:
                found = 0 if markers is None else len(markers)
                return None, f"board not found ({found} markers)"
            pts, ok = refine_saddles(gray, np.asarray(corners, float).reshape(-1, 2))
            ids, pts = np.asarray(ids).ravel()[ok], pts[ok]
            if len(ids) < MIN_VIEW_CORNERS:
                return None, f"only {len(ids)} corners found (need {MIN_VIEW_CORNERS})"
            obj = self.corners[np.asarray(ids).ravel()]
            if np.linalg.matrix_rank(obj[:, :2] - obj[:, :2].mean(axis=0), tol=1e-9) < 2:
                return None, "the corners found lie on one line"
            return BoardView(name, pts, obj), ""
        flags = cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY
        ok, corners = cv2.findChessboardCornersSB(gray, self.pattern, flags=flags)
        if not ok:
            return None, f"board not found (a whole {self.pattern[0]}x{self.pattern[1]}-corner checkerboard)"
        return BoardView(name, np.asarray(corners, float).reshape(-1, 2), self.corners.copy()), ""


#: Attempts at a pose whose board is in view before one partly out of view is kept.
POSE_ATTEMPTS = 50
#: Share of a ChArUco board's corners in view in a random pose (1): boards reach into the
#: image's corners, where the distortion is strongest, only partly in view.
PARTIAL_IN_VIEW = 0.7


def random_board_poses(n: int, camera, board: Board, distance: tuple[float, float], tilt_deg: float,
                       rng: np.random.Generator) -> list[np.ndarray]:
    """``camera_from_board`` (4x4) of n views spread over the image: the board's centre at
    ``distance`` (m) along the ray of a point drawn over the image, its normal within
    ``tilt_deg`` of facing the camera, turned in its plane by up to 30 deg; a checkerboard
    (found only whole) wholly in view, a ChArUco board's corners at least PARTIAL_IN_VIEW (redrawn up to
    POSE_ATTEMPTS times). ``rng`` draws the poses."""
    W, H = board.size
    outline = np.array([[0, 0, 0], [W, 0, 0], [W, H, 0], [0, H, 0]], float)
    partial = board.cfg.kind == "charuco"
    out = []
    for _ in range(n):
        for _ in range(POSE_ATTEMPTS):
            px = np.array([rng.uniform(0.05, 0.95) * camera.width, rng.uniform(0.05, 0.95) * camera.height])
            ray = camera.rays_camera(px[None])[0]
            c = ray * rng.uniform(*distance)
            axis = rng.normal(size=3)
            axis[2] = 0.0
            axis /= np.linalg.norm(axis)
            R_tilt, _ = cv2.Rodrigues(axis * np.radians(rng.uniform(-tilt_deg, tilt_deg)))
            R_spin, _ = cv2.Rodrigues(np.array([0.0, 0.0, np.radians(rng.uniform(-30, 30))]))
            R = R_tilt @ R_spin                    # board z along the camera's z: facing it
            T = np.eye(4)
            T[:3, :3] = R
            T[:3, 3] = c - R @ np.array([W / 2, H / 2, 0.0])
            pc = (board.corners if partial else outline) @ R.T + T[:3, 3]
            uv = pc[:, :2] / pc[:, 2:3] * [camera.cfg.fx, camera.cfg.fy] + [camera.cfg.cx, camera.cfg.cy]
            inside = np.all((uv > 8) & (uv < [camera.width - 8, camera.height - 8]), axis=1)
            if inside.mean() >= (PARTIAL_IN_VIEW if partial else 1.0):
                break
        out.append(T)
    return out


#: The stations of a stratified view plan, in the order they are shown: where the board's
#: centre is aimed (fractions of the image's width and height), how far (0 the near end of
#: the distance range .. 1 the far end), its tilt (deg, at most the video's tilt_deg), the
#: direction of the tilt's axis in the image plane (deg from the image's u axis; None: across
#: the way out from the image centre, the outer side nearer) and the turn in its plane (deg).
#: All are at the near end: a board that fills the frame puts corners all over the image at
#: once, into its corners, where the distortion is largest and otherwise extrapolated. Four
#: are tilted steeply about four axes (they fix the focal length against the distance), four
#: aimed at the image's quadrants (a board smaller than the frame reaches its corners), seven
#: nearly face the camera, tilted a little about different axes and turned in their plane.
#: Any prefix mixes the three kinds, so fewer views keep the coverage and more repeat the
#: stations. From 15 rendered views of the 16x11 board of configs/calibration/, seeds 3-10,
#: the distortion came within 0.030-0.079 px over the image; the earlier plan of corner,
#: edge and mid-distance views gave 0.036-0.161 px.
PLAN_STATIONS = (
    # u,    v,    dist, tilt, axis, spin
    (0.50, 0.50, 0.00, 50.0, 0.0, 0.0),        # near, steep about u
    (0.35, 0.35, 0.00, 8.0, None, 5.0),        # top-left quadrant
    (0.50, 0.50, 0.00, 5.0, 0.0, 5.0),         # near, nearly facing the camera
    (0.50, 0.50, 0.00, 50.0, 90.0, 0.0),       # steep about v
    (0.65, 0.65, 0.00, 8.0, None, -5.0),       # bottom-right quadrant
    (0.50, 0.50, 0.00, 5.0, 90.0, -5.0),       # nearly facing
    (0.65, 0.35, 0.00, 8.0, None, 10.0),       # top-right quadrant
    (0.50, 0.50, 0.00, 50.0, 45.0, 0.0),       # steep about a diagonal
    (0.50, 0.50, 0.00, 5.0, 45.0, 10.0),       # nearly facing
    (0.35, 0.65, 0.00, 8.0, None, -10.0),      # bottom-left quadrant
    (0.50, 0.50, 0.00, 50.0, 135.0, 0.0),      # steep about the other diagonal
    (0.50, 0.50, 0.00, 5.0, 135.0, -10.0),     # nearly facing
    (0.50, 0.50, 0.00, 5.0, 180.0, 0.0),
    (0.50, 0.50, 0.00, 5.0, 270.0, 0.0),
    (0.50, 0.50, 0.00, 5.0, 225.0, 5.0),
)
#: Random jitter of a planned pose, 1-sigma: the aim (fraction of the image), the distance
#: (fraction of the range), the tilt, its axis and the turn (deg).
PLAN_JITTER = (0.02, 0.05, 3.0, 10.0, 5.0)
#: Steps of a planned aim towards the image centre (fraction of the way) when too little of
#: the board is in view.
PLAN_STEPS = 10


def _board_pose(camera, board: Board, aim_px: np.ndarray, dist: float, tilt_deg: float,
                axis_deg: float, spin_deg: float) -> np.ndarray:
    """camera_from_board (4x4) with the board's centre ``dist`` m along the ray of the pixel
    ``aim_px`` (2,), turned by ``spin_deg`` in its plane and tilted by ``tilt_deg`` about the
    camera-plane axis at ``axis_deg`` from the image's u axis."""
    W, H = board.size
    c = camera.rays_camera(np.asarray(aim_px, float)[None])[0] * dist
    a = np.radians(axis_deg)
    R_tilt, _ = cv2.Rodrigues(np.array([np.cos(a), np.sin(a), 0.0]) * np.radians(tilt_deg))
    R_spin, _ = cv2.Rodrigues(np.array([0.0, 0.0, np.radians(spin_deg)]))
    R = R_tilt @ R_spin
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = c - R @ np.array([W / 2, H / 2, 0.0])
    return T


def _in_view(camera, board: Board, T: np.ndarray, margin: float = 8.0) -> float:
    """Share (1) of the board's corners (a checkerboard: of its outline) that land at least
    ``margin`` px inside the image in the pose camera_from_board ``T`` (4x4), lens ignored."""
    W, H = board.size
    pts = board.corners if board.cfg.kind == "charuco" else np.array(
        [[0, 0, 0], [W, 0, 0], [W, H, 0], [0, H, 0]], float)
    pc = pts @ T[:3, :3].T + T[:3, 3]
    uv = pc[:, :2] / pc[:, 2:3] * [camera.cfg.fx, camera.cfg.fy] + [camera.cfg.cx, camera.cfg.cy]
    return float(np.mean(np.all((uv > margin) & (uv < [camera.width - margin, camera.height - margin]), axis=1)))


def planned_board_poses(n: int, camera, board: Board, distance: tuple[float, float], tilt_deg: float,
                        rng: np.random.Generator) -> list[np.ndarray]:
    """``camera_from_board`` (4x4) of n views of ``board`` by ``camera`` (a
    :class:`~coretray_cli.vision.camera.PinholeCamera`) laid out as a careful calibration is shown:
    the stations of PLAN_STATIONS in turn (repeated beyond their number), each jittered by
    PLAN_JITTER drawn from ``rng``; the distances within ``distance`` (m), the tilts at most
    ``tilt_deg`` (deg). A pose with too little of the board in view (a ChArUco board's
    corners: PARTIAL_IN_VIEW, a checkerboard: whole) has its aim moved towards the image
    centre, and then the board away, until enough is."""
    ja, jd, jt, jx, js = PLAN_JITTER
    near, far = distance
    centre = np.array([camera.width, camera.height], float) / 2
    need = PARTIAL_IN_VIEW if board.cfg.kind == "charuco" else 1.0
    out = []
    for k in range(n):
        u, v, d, tilt, axis, spin = PLAN_STATIONS[k % len(PLAN_STATIONS)]
        aim = np.array([u, v]) + rng.normal(0.0, ja, 2)
        aim_px = np.clip(aim, 0.05, 0.95) * [camera.width, camera.height]
        dist = near + np.clip(d + rng.normal(0.0, jd), 0.0, 1.0) * (far - near)
        tilt = float(np.clip(tilt + rng.normal(0.0, jt), 0.0, tilt_deg))
        if axis is None:                       # across the way out: the outer side nearer
            out_u, out_v = u - 0.5, (v - 0.5) * camera.height / camera.width
            axis = np.degrees(np.arctan2(out_u, -out_v))
        axis, spin = axis + rng.normal(0.0, jx), spin + rng.normal(0.0, js)
        for step in range(2 * PLAN_STEPS + 1):
            shift = min(step, PLAN_STEPS) / PLAN_STEPS
            farther = max(step - PLAN_STEPS, 0) / PLAN_STEPS
            T = _board_pose(camera, board, aim_px + shift * (centre - aim_px),
                            dist + farther * (far - dist), tilt, axis, spin)
            if _in_view(camera, board, T) >= need:
                break
        out.append(T)
    return out
