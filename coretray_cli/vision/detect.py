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

    contour: np.ndarray        # (N,2) boundary pixels (int), px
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
        """Binary ball mask (uint8 0/255) of a BGR image, opened (isolated specks removed).

        Holes (the specular highlight) need no closing: only the outer contour is used.
        """
        hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
        lo, hi = self._ranges[0]
        m = cv2.inRange(hsv, lo, hi)
        for lo, hi in self._ranges[1:]:
            m |= cv2.inRange(hsv, lo, hi)
        if self._kernel is not None:
            m = cv2.morphologyEx(m, cv2.MORPH_OPEN, self._kernel)
        return m

    def find(self, frame: np.ndarray, window: tuple[int, int, int, int] | None = None) -> Blob | None:
        """The largest blob inside ``window`` = (x0, y0, x1, y1) px (whole frame if None)."""
        h, w = frame.shape[:2]
        x0, y0, x1, y1 = window if window is not None else (0, 0, w, h)
        # A window of a frame decoded by another thread is not in this core's cache: a
        # compact copy (a streaming memcpy per row) and the colour conversion of the copy
        # cost less than converting the strided window in place (measured in the tracking
        # loop: ~9 us less on a 130x130 px window, of ~110 us per frame).
        roi = np.ascontiguousarray(frame[y0:y1, x0:x1]) if window is not None else frame
        # contours come back in full-frame pixels (findContours' offset): no per-frame
        # numpy arithmetic on them
        contours, _ = cv2.findContours(self.mask(roi), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE,
                                       offset=(x0, y0))
        if not contours:
            return None
        if len(contours) == 1:
            best, area = contours[0], cv2.contourArea(contours[0])
        else:
            areas = [cv2.contourArea(c) for c in contours]
            k = int(np.argmax(areas))
            best, area = contours[k], areas[k]
        if area < self.min_area:
            return None
        (u, v), r = cv2.minEnclosingCircle(best)
        bx, by, bw, bh = cv2.boundingRect(best)
        touches = ((bx <= x0 and x0 > 0) or (by <= y0 and y0 > 0)
                   or (bx + bw >= x1 and x1 < w) or (by + bh >= y1 and y1 < h))
        return Blob(best.reshape(-1, 2), float(area), np.array([u, v]), float(r), touches)


def fit_cones(camera: PinholeCamera, contours: list[np.ndarray],
              image_size: tuple[int, int] | None = None, iterations: int = 6) -> list[ConeFit | None]:
    """Least-squares silhouette cones of spheres, one per contour (each (N_k,2) px).

    Solves ``r_i . w = 1`` (normal equations) over each contour's rays r_i, all contours
    in one vectorised pass; the residual ``r_i . w - 1`` divided by ``|w| sin(beta)`` is a
    point's angular distance from the cone (to first order), converted to px at the focal
    length. Points on the image border are not silhouette and are left out. In a contour
    with residuals above 2 px (a blob merged with something else), points farther than
    ``max(1 px, 3.5 x 1.4826 median |residual|)`` are dropped and its cone refitted, up to
    ``iterations`` times. A contour with fewer than 8 usable points gives None.
    """
    F = len(contours)
    if F == 0:
        return []
    arrays = [np.asarray(c).reshape(-1, 2) for c in contours]
    pts = np.concatenate(arrays).astype(float)
    frame = np.repeat(np.arange(F), [len(a) for a in arrays])
    if image_size is not None:
        w, h = image_size
        keep = (pts[:, 0] > 0) & (pts[:, 1] > 0) & (pts[:, 0] < w - 1) & (pts[:, 1] < h - 1)
        if not keep.all():
            pts, frame = pts[keep], frame[keep]
    count = np.bincount(frame, minlength=F)
    present = np.flatnonzero(count)
    if present.size == 0:
        return [None] * F
    n_pts = count[present]
    starts = np.concatenate([[0], np.cumsum(n_pts)[:-1]])
    rays = camera.rays_camera(pts)
    f = 0.5 * (camera.cfg.fx + camera.cfg.fy)
    # normal equations of r . w = 1 per contour: [sum r r^T | sum r] = R^T [R | 1], one small
    # matrix product each (a quarter of the cost of elementwise products and reduceat)
    ext = np.empty((len(rays), 4))
    ext[:, :3] = rays
    ext[:, 3] = 1.0
    normal = np.empty((len(present), 3, 4))
    for j, (a, b) in enumerate(zip(starts.tolist(), (starts + n_pts).tolist())):
        np.matmul(rays[a:b].T, ext[a:b], out=normal[j])
    W, ok = _solve_cones(normal, n_pts)
    seg = np.repeat(np.arange(len(present)), n_pts)
    with np.errstate(invalid="ignore"):
        res = np.abs(np.einsum("ij,ij->i", rays, W[seg]) - 1.0) * _px_scale(W, f)[seg]   # px
    # Robust refits only where needed (typically a few % of the frames), contour by contour,
    # so that the clean majority is not re-evaluated on every refit round.
    use = np.ones(len(rays), bool)
    worst = np.maximum.reduceat(np.nan_to_num(res, nan=np.inf), starts)
    for j in np.flatnonzero(ok & (worst > 2.0)):
        sl = slice(starts[j], starts[j] + n_pts[j])
        W[j], ok[j], res[sl], use[sl] = _robust_refit(rays[sl], res[sl], W[j], f, iterations)
    n_use = np.add.reduceat(use, starts)
    ms = np.add.reduceat(np.where(use, res * res, 0.0), starts) / n_use
    norm = np.sqrt(np.einsum("ij,ij->i", W, W))
    out: list[ConeFit | None] = [None] * F
    for j in np.flatnonzero(ok & (W[:, 2] > 0)):
        out[present[j]] = ConeFit(W[j] / norm[j], float(np.arccos(1.0 / norm[j])),
                                  float(np.sqrt(ms[j])), int(n_use[j]))
    return out


def _solve_cones(normal: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """w of each cone (P,3) from its normal equations ``[sum r r^T | sum r]`` (P,3,4) over
    n points; ok where solvable and a proper cone (|w| > 1), W NaN elsewhere."""
    M = normal[:, :, :3]
    ok = (n >= 8) & (np.abs(np.linalg.det(M)) > 1e-300)
    W = np.full((len(normal), 3), np.nan)
    if ok.any():
        W[ok] = np.linalg.solve(M[ok], normal[ok, :, 3:])[..., 0]
    with np.errstate(invalid="ignore"):
        ok &= np.einsum("ij,ij->i", W, W) > 1.0
    return W, ok


def _px_scale(W: np.ndarray, f: float) -> np.ndarray:
    """px per unit of ``r . w - 1``: f / (|w| sin beta) = f / sqrt(|w|^2 - 1)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return f / np.sqrt(np.einsum("ij,ij->i", W, W) - 1.0)


def _robust_refit(rays: np.ndarray, res: np.ndarray, w: np.ndarray, f: float, iterations: int):
    """Refit one contour's cone without its outliers (see :func:`fit_cones`).

    rays (n,3); res (n,) the |residuals| (px) of w, the fit to all points. Returns
    (w, ok, |residuals| of the final fit, inlier mask).
    """
    use = np.ones(len(rays), bool)
    ok = True
    for _ in range(iterations):
        if res[use].max() <= 2.0:
            break
        new = res <= max(1.0, 3.5 * 1.4826 * float(np.median(res[use])))
        if new.sum() < 8 or np.array_equal(new, use):
            break
        use = new
        r = rays[use]
        normal = np.concatenate([r.T @ r, r.sum(axis=0)[:, None]], axis=1)
        W, good = _solve_cones(normal[None], np.array([len(r)]))
        w, ok = W[0], bool(good[0])
        if not ok:
            break
        res = np.abs(rays @ w - 1.0) * _px_scale(W, f)[0]
    return w, ok, res, use


def fit_cone(camera: PinholeCamera, contour: np.ndarray, image_size: tuple[int, int] | None = None,
             iterations: int = 6) -> ConeFit | None:
    """The silhouette cone of one contour (N,2, px); see :func:`fit_cones`."""
    return fit_cones(camera, [contour], image_size, iterations)[0]
