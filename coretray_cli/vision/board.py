"""Calibration boards: their corners, their printed pattern, and finding them in an image.

Checkerboards are found by OpenCV's ``findChessboardCornersSB`` (whole board, sub-pixel
corners); ChArUco boards by ``aruco.CharucoDetector`` (any part with enough markers, each
corner named by its id). See :mod:`coretray_cli.config.board` for the board frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from coretray_cli.config.board import BoardConfig

#: Fewest corners of one view used for calibration (1): six points fix a view's pose
#: (six unknowns) with margin for the intrinsics.
MIN_VIEW_CORNERS = 6
#: Texels of the rendered pattern per square (1): several per image pixel at any distance
#: a board is filmed from.
TEXELS_PER_SQUARE = 96
#: White paper around the printed pattern, in squares (1).
MARGIN_SQUARES = 0.75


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
            self._detector = cv2.aruco.CharucoDetector(self._board, cv2.aruco.CharucoParameters(), params)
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
            if len(ids) < MIN_VIEW_CORNERS:
                return None, f"only {len(ids)} corners found (need {MIN_VIEW_CORNERS})"
            obj = self.corners[np.asarray(ids).ravel()]
            if np.linalg.matrix_rank(obj[:, :2] - obj[:, :2].mean(axis=0), tol=1e-9) < 2:
                return None, "the corners found lie on one line"
            return BoardView(name, np.asarray(corners, float).reshape(-1, 2), obj), ""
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
