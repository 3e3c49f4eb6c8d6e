"""The silhouette cone of a sphere, fitted to outline points by least squares.

The rays through a sphere's outline all make the same angle beta with the ray through its
centre, ``d . r_i = cos beta``, so ``w = d / cos beta`` solves the linear system
``r_i . w = 1`` over the outline points' (undistorted) rays. The fitted axis ``d`` is the
ray of the sphere's centre itself. This removes the perspective bias of any image-plane
circle or ellipse centre: off the optical axis a sphere images as an ellipse whose centre
lies farther out than the projection of the sphere's centre, by about
``f tan(gamma) sec(gamma)^2 sin(beta)^2`` px at off-axis angle gamma (half the sum of
``f tan(gamma +- beta)``, the ends of its major axis, less ``f tan(gamma)``). Outline
points that disagree with the cone by more than a few MADs (a touching distractor, the
image border, a blurred streak) are dropped and the cone refitted. ``beta`` gives the
ball's apparent size for the plausibility check.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coretray_cli.vision.camera import PinholeCamera

#: Fewest outline points a cone is fitted to (1): three unknowns, and below a handful of
#: points a blob is a speck, not a ball's outline.
MIN_CONE_POINTS = 8
#: A cone whose worst point is farther than this (px) is refitted without its outliers:
#: a clean outline of a rendered or filmed ball stays within about 1 px.
REFIT_TRIGGER_PX = 2.0
#: Outliers lie more than this many robust standard deviations from the cone (1).
OUTLIER_SIGMAS = 3.5
#: ... but never closer than this (px): pixel quantisation alone spreads a contour by ~0.5 px.
OUTLIER_FLOOR_PX = 1.0
#: Median absolute deviation -> standard deviation of a normal distribution (1).
MAD_TO_SIGMA = 1.4826


@dataclass
class ConeFit:
    """The silhouette cone of a sphere: centre ray (camera frame) and half-angle beta (rad)."""

    axis: np.ndarray           # (3,) unit, camera frame
    half_angle: float          # rad
    rms_px: float              # rms residual of the inliers, px
    n_inliers: int


def fit_cones(camera: PinholeCamera, contours: list[np.ndarray],
              image_size: tuple[int, int] | None = None, iterations: int = 6,
              weights: list[np.ndarray] | None = None) -> list[ConeFit | None]:
    """Least-squares silhouette cones of spheres seen by ``camera``, one per contour (each
    (N_k,2) px), its points weighted by ``weights`` (each (N_k,), 1) if given.

    Solves ``r_i . w = 1`` (normal equations) over each contour's rays r_i, all contours
    in one vectorised pass; the residual ``r_i . w - 1`` divided by ``|w| sin(beta)`` is a
    point's angular distance from the cone (to first order), converted to px at the focal
    length. Points on the image border (image_size = (width, height) px) are not
    silhouette and are left out. In a contour with residuals above REFIT_TRIGGER_PX (a blob
    merged with something else), points farther than ``max(OUTLIER_FLOOR_PX, OUTLIER_SIGMAS
    x MAD_TO_SIGMA x median |residual|)`` are dropped and its cone refitted, up to
    ``iterations`` times. A contour with fewer than MIN_CONE_POINTS usable points gives None.
    """
    F = len(contours)
    if F == 0:
        return []
    arrays = [np.asarray(c).reshape(-1, 2) for c in contours]
    pts = np.concatenate(arrays).astype(float)
    frame = np.repeat(np.arange(F), [len(a) for a in arrays])
    wts = None if weights is None else np.concatenate([np.asarray(x, float).ravel() for x in weights])
    if image_size is not None:
        w, h = image_size
        keep = (pts[:, 0] > 0) & (pts[:, 1] > 0) & (pts[:, 0] < w - 1) & (pts[:, 1] < h - 1)
        if not keep.all():
            pts, frame = pts[keep], frame[keep]
            wts = None if wts is None else wts[keep]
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
    if wts is not None:
        ext *= wts[:, None]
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
    for j in np.flatnonzero(ok & (worst > REFIT_TRIGGER_PX)):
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
    ok = (n >= MIN_CONE_POINTS) & (np.abs(np.linalg.det(M)) > 1e-300)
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

    The refit weighs the points it keeps equally, whatever the weights of the first fit.
    Measured on the hostile sample run and four more seeds (a few % of the frames are
    refitted): keeping the steepness weights here raised the largest theta error from
    0.26-0.32 to 0.27-0.43 deg, while dropping them from the first fit too gave 0.31-0.56.
    """
    use = np.ones(len(rays), bool)
    ok = True
    for _ in range(iterations):
        if res[use].max() <= REFIT_TRIGGER_PX:
            break
        new = res <= max(OUTLIER_FLOOR_PX, OUTLIER_SIGMAS * MAD_TO_SIGMA * float(np.median(res[use])))
        if new.sum() < MIN_CONE_POINTS or np.array_equal(new, use):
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
    """The silhouette cone of one contour (N,2, px); ``camera``, ``image_size`` and
    ``iterations`` as in :func:`fit_cones`."""
    return fit_cones(camera, [contour], image_size, iterations)[0]
