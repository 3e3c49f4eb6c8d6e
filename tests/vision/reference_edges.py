"""The edge search along rays and the robust circle fit written as whole-array numpy
operations: the reference that the compiled loops of ``coretray_cli.vision.kernels`` must
reproduce (tests/vision/test_kernels.py)."""

import cv2
import numpy as np

from coretray_cli.vision.edges import (CIRCLE_FLOOR_PX, CIRCLE_OUTLIER_SIGMAS, FALL_END, MAD_TO_SIGMA,
                                       MIN_CONTRAST_DN, MIN_POINTS, WIDTH_SLACK_PX, WIDTH_TOLERANCE)


def locate(finder, prof, t, radius, band, half_extent):
    """(edge distance px, contrast DN, width px) per ray, as ``EdgeFinder._locate``."""
    n, m = prof.shape
    rows = np.arange(n)
    g = cv2.filter2D(prof, -1, finder._deriv[None, :], borderType=cv2.BORDER_REPLICATE)
    cand = np.zeros((n, m), bool)
    cand[:, 1:-1] = (g[:, 1:-1] <= g[:, :-2]) & (g[:, 1:-1] < g[:, 2:])
    if band is None:
        score = np.where(cand, g, np.inf)
    else:
        off = (t[None, :] - np.reshape(radius, (-1, 1))) / band
        weight = np.where(np.abs(off) <= 1.0, np.exp(-off * off), 0.0).astype(np.float32)
        score = np.where(cand & (weight > 0), g * weight, np.inf)
    jc = np.argmin(score, axis=1)
    gc = g[rows, jc]
    has = np.isfinite(score[rows, jc]) & (gc < 0)
    gc = np.where(has, gc, -1.0)
    e = max(int(round(half_extent / finder.step)), 1)
    calm = g >= (FALL_END * gc)[:, None]
    j = np.arange(m)[None, :]
    d = j - jc[:, None]
    lo = np.where(calm & (d < 0) & (d >= -e), j, -1).max(axis=1)
    lo = np.where(lo < 0, jc - e, lo)
    hi = np.where(calm & (d > 0) & (d <= e), j, m).min(axis=1)
    hi = np.where(hi >= m, jc + e, hi)
    has &= (lo >= 0) & (hi < m)
    lo, hi = np.maximum(lo, 0), np.minimum(hi, m - 1)
    c_in, c_out = prof[rows, lo], prof[rows, hi]
    contrast = c_in - c_out
    mid = 0.5 * (c_in + c_out)
    above = (prof > mid[:, None]) & (j >= lo[:, None]) & (j < hi[:, None])
    k = np.where(above, j, -1).max(axis=1)
    has &= k >= 0
    k = np.minimum(np.maximum(k, 0), m - 2)
    a, b = prof[rows, k], prof[rows, k + 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.minimum(np.maximum((a - mid) / (a - b), 0.0), 1.0)
    te = t[k] + finder.step * frac
    has &= contrast >= MIN_CONTRAST_DN
    return np.where(has, te, np.nan), contrast, contrast / -gc


def fit_circle(points, iterations=3):
    """(centre px, radius px, inliers, rms px) of the robust Kasa circle, or None, as
    ``edges.fit_circle``; the normal equations solved by numpy."""
    use = np.isfinite(points[:, 0])
    if use.sum() < MIN_POINTS:
        return None
    fin = use.copy()
    x, y = np.where(fin, points[:, 0], 0.0), np.where(fin, points[:, 1], 0.0)
    A = np.column_stack([x, y, np.ones_like(x)])
    rhs = -(x * x + y * y)
    for _ in range(iterations):
        Au = A[use]
        N = Au.T @ Au
        if not abs(np.linalg.det(N)) > 1e-12 * max(np.abs(N).max(), 1e-300) ** 3:
            return None                                           # (near) singular: points on a line
        sol = np.linalg.solve(N, Au.T @ rhs[use])
        cx, cy = -0.5 * sol[0], -0.5 * sol[1]
        r2 = cx * cx + cy * cy - sol[2]
        if not r2 > 0:
            return None
        r = float(np.sqrt(r2))
        res = np.abs(np.hypot(x - cx, y - cy) - r)
        med = float(np.sort(res[use])[use.sum() // 2])        # the upper median, as np.partition gives
        new = fin & (res <= max(CIRCLE_FLOOR_PX, CIRCLE_OUTLIER_SIGMAS * MAD_TO_SIGMA * med))
        if new.sum() < MIN_POINTS:
            return None
        if np.array_equal(new, use):
            break
        use = new
    return np.array([cx, cy]), r, use, float(np.sqrt(np.mean(res[use] ** 2)))


def sample(finder, frame, centre, radius, reach):
    """(t px, profiles (n, m) DN, in_image) of the rays, as ``EdgeFinder.find`` samples them:
    the positions and their window by numpy, the chroma image interpolated by OpenCV."""
    h, w = frame.shape[:2]
    u, v = float(centre[0]), float(centre[1])
    t0 = max(radius - reach, 1.0)
    m = int(np.ceil((radius + reach - t0) / finder.step)) + 1
    t = (t0 + finder.step * np.arange(m)).astype(np.float32)
    xs = u + finder.directions[:, 0:1].astype(np.float32) * t
    ys = v + finder.directions[:, 1:2].astype(np.float32) * t
    x_lo, x_hi, y_lo, y_hi = xs.min(axis=1), xs.max(axis=1), ys.min(axis=1), ys.max(axis=1)
    in_image = (x_lo >= 0) & (x_hi <= w - 1) & (y_lo >= 0) & (y_hi <= h - 1)
    x0, y0 = max(int(x_lo.min()) - 1, 0), max(int(y_lo.min()) - 1, 0)
    x1, y1 = min(int(x_hi.max()) + 3, w), min(int(y_hi.max()) + 3, h)
    if x1 - x0 < 2 or y1 - y0 < 2 or not in_image.any():
        return t, None, in_image
    roi = finder.chroma(frame[y0:y1, x0:x1])
    return t, cv2.remap(roi, xs - x0, ys - y0, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE), in_image


def select(finder, te, contrast, width, in_image, centre):
    """(points (n, 2) px, contrast DN) of the rays whose fall is not too wide, as
    ``EdgeFinder._select`` keeps them."""
    u, v = float(centre[0]), float(centre[1])
    ok = np.isfinite(te) & in_image
    wok = width[ok & np.isfinite(width)]
    if len(wok) >= MIN_POINTS:
        ok &= width <= np.float32(WIDTH_TOLERANCE * float(np.sort(wok)[len(wok) // 2]) + WIDTH_SLACK_PX)
    te = np.where(ok, te, np.nan)
    pts = np.column_stack([u + finder.directions[:, 0] * te, v + finder.directions[:, 1] * te])
    return pts, np.where(ok, contrast, np.nan)
