"""Finding the ball in one frame: colour mask, clean-up, largest blob, its centre.

Two centre estimates are computed for every blob:

* ``mec``: the centre of the blob contour's minimum enclosing circle (the paper's, Sec. II-B).
* ``refined``: a least-squares fit of the silhouette *cone*. The rays through a sphere's
  outline all make the same angle beta with the ray through its centre, ``d . r_i = cos
  beta``, so ``w = d / cos beta`` solves the linear system ``r_i . w = 1`` over the contour
  points' (undistorted) rays. The fitted axis ``d`` is the ray of the sphere's centre
  itself. This removes the perspective bias of any image-plane circle or ellipse centre:
  off the optical axis a sphere images as an ellipse whose centre lies farther out than
  the projection of the sphere's centre, by about ``f tan(gamma) tan(beta)^2 / 2`` px at
  off-axis angle gamma. Contour points that disagree with the cone by more than a few
  MADs (a touching distractor, the image border, a blurred streak) are dropped and the cone
  refitted. ``beta`` gives the ball's apparent size for the plausibility check.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from coretray_cli.config.camera import BallColour, Detection as DetectionSettings
from coretray_cli.vision.camera import PinholeCamera

CENTRE_METHODS = ("refined", "mec")


@dataclass
class Blob:
    """The largest ball-coloured blob of a frame (pixel coordinates of the full frame)."""

    contour: np.ndarray        # (N,2) boundary pixels, px
    area: float                # px^2
    mec_centre: np.ndarray     # (2,) px
    mec_radius: float          # px
    touches_window: bool       # the blob reaches the edge of the searched window


@dataclass
class ConeFit:
    """The silhouette cone of a sphere: centre ray (camera frame) and half-angle beta (rad)."""

    axis: np.ndarray           # (3,) unit, camera frame
    half_angle: float          # rad
    rms_px: float              # rms residual of the inliers, px
    n_inliers: int


class BallDetector:
    """Colour segmentation of the ball with the camera config's HSV range and settings."""

    def __init__(self, colour: BallColour, settings: DetectionSettings):
        lo, hi = np.array(colour.hsv_lower, np.uint8), np.array(colour.hsv_upper, np.uint8)
        if lo[0] <= hi[0]:
            self._ranges = [(lo, hi)]
        else:                                   # hue wraps through red
            self._ranges = [(lo, np.array([179, hi[1], hi[2]], np.uint8)),
                            (np.array([0, lo[1], lo[2]], np.uint8), hi)]
        k = settings.morph_kernel_px
        self._kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)) if k > 1 else None
        self.min_area = settings.min_area_px

    def mask(self, bgr: np.ndarray) -> np.ndarray:
        """Binary ball mask (uint8 0/255) of a BGR image, opened and closed."""
        hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
        lo, hi = self._ranges[0]
        m = cv2.inRange(hsv, lo, hi)
        for lo, hi in self._ranges[1:]:
            m |= cv2.inRange(hsv, lo, hi)
        if self._kernel is not None:
            m = cv2.morphologyEx(m, cv2.MORPH_OPEN, self._kernel)
            m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, self._kernel)
        return m

    def find(self, frame: np.ndarray, window: tuple[int, int, int, int] | None = None) -> Blob | None:
        """The largest blob inside ``window`` = (x0, y0, x1, y1) px (whole frame if None)."""
        h, w = frame.shape[:2]
        x0, y0, x1, y1 = window if window is not None else (0, 0, w, h)
        m = self.mask(frame[y0:y1, x0:x1])
        contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        if not contours:
            return None
        best = max(contours, key=cv2.contourArea)
        area = float(cv2.contourArea(best))
        if area < self.min_area:
            return None
        (u, v), r = cv2.minEnclosingCircle(best)
        pts = best.reshape(-1, 2)
        bx0, by0 = pts.min(axis=0)
        bx1, by1 = pts.max(axis=0)
        touches = bool((bx0 <= 0 and x0 > 0) or (by0 <= 0 and y0 > 0)
                       or (bx1 >= x1 - x0 - 1 and x1 < w) or (by1 >= y1 - y0 - 1 and y1 < h))
        pts = pts.astype(np.float64) + [x0, y0]
        return Blob(pts, area, np.array([u + x0, v + y0]), float(r), touches)


def fit_cone(camera: PinholeCamera, contour: np.ndarray, image_size: tuple[int, int] | None = None,
             iterations: int = 3) -> ConeFit | None:
    """Least-squares silhouette cone of a sphere from its contour pixels (N,2, px).

    Points on the image border are not silhouette and are left out; then points whose
    residual exceeds ``max(1 px, 3.5 MAD)`` are dropped and the fit repeated.
    """
    pts = np.asarray(contour, dtype=float)
    if image_size is not None:
        w, h = image_size
        keep = (pts[:, 0] > 0) & (pts[:, 1] > 0) & (pts[:, 0] < w - 1) & (pts[:, 1] < h - 1)
        pts = pts[keep]
    if len(pts) < 8:
        return None
    rays = camera.rays_camera(pts)
    f = 0.5 * (camera.cfg.fx + camera.cfg.fy)
    use = np.ones(len(rays), bool)
    for i in range(iterations + 1):
        w_vec, *_ = np.linalg.lstsq(rays[use], np.ones(int(use.sum())), rcond=None)
        norm = float(np.linalg.norm(w_vec))
        if not np.isfinite(norm) or norm <= 1.0:
            return None
        axis = w_vec / norm
        beta = float(np.arccos(1.0 / norm))
        # angular distance of each ray from the cone, in px at the focal length
        res = f * (np.arccos(np.clip(rays @ axis, -1.0, 1.0)) - beta)
        if i == iterations:
            break
        mad = 1.4826 * float(np.median(np.abs(res[use] - np.median(res[use]))))
        new = np.abs(res) <= max(1.0, 3.5 * mad)
        if new.sum() < 8 or np.array_equal(new, use):
            break
        use = new
    if axis[2] <= 0:
        return None
    return ConeFit(axis, beta, float(np.sqrt(np.mean(res[use] ** 2))), int(use.sum()))
