"""The per-frame inner loops of the outline tracker, compiled by Numba.

The chroma image of the window around the ball (:func:`chroma_image`), where the samples
along the rays lie (:func:`ray_samples`), the edge search along each ray
(:func:`ray_edges`), the fall-width check of the edges found (:func:`keep_edges`) and the
robust circle through the edge points (:func:`circle_fit`) run once or twice on every frame,
on 64 rays of 20-60 samples. Written with whole-array numpy operations the edge search cost
0.35 ms and the circle 0.15 ms a call, almost all of it the overhead of forty small array
operations; as loops compiled once (and cached on disk) each costs a few microseconds. They
compute what the array form computes, in the same precision: float32 along the rays as the
chroma samples are, float64 for the circle. The array form is kept in
``tests/vision/reference_edges.py`` and the tests check the two agree.

The rules themselves are documented where they are used: :meth:`EdgeFinder._locate
<coretray_cli.vision.edges.EdgeFinder._locate>`, :meth:`EdgeFinder._select
<coretray_cli.vision.edges.EdgeFinder._select>` and :func:`~coretray_cli.vision.edges.fit_circle`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Numba's options: IEEE results of a division by zero (inf, NaN) as in numpy, no fast-math
#: reassociation, the machine code cached next to the module after the first compile.
_JIT = dict(cache=True, error_model="numpy", nogil=True)


@njit(**_JIT)
def chroma_image(bgr, table, w):
    """The chroma image ``c = w . (T[B], T[G], T[R])`` of a BGR image (h, w, 3) uint8: T the
    linear-light table (256,) float32 of the camera's tone curve, w (3,) float32 the chroma
    direction over (B, G, R). Returns (h, w) float32 (DN of linear light). One pass with the
    lookups fused, where OpenCV's LUT then transform make two over a float32 copy."""
    h, wd = bgr.shape[0], bgr.shape[1]
    out = np.empty((h, wd), np.float32)
    w0, w1, w2 = w[0], w[1], w[2]
    for i in range(h):
        for j in range(wd):
            out[i, j] = w0 * table[bgr[i, j, 0]] + w1 * table[bgr[i, j, 1]] + w2 * table[bgr[i, j, 2]]
    return out


@njit(**_JIT)
def ray_edges(prof, g, t, radius, band, e, step, fall_end, min_contrast):
    """Edge distance, contrast and fall width along each ray (see ``EdgeFinder._locate``).

    prof : (n, m) float32 chroma c along the rays (DN); g : (n, m) float32 its smoothed
    derivative (DN/px); t : (m,) float32 distances of the samples (px); radius : (n,)
    float64 expected outline on each ray (px) and band (px): a fall is discounted by
    exp(-off^2), off = (t - radius) / band, and not taken beyond |off| = 1 (band <= 0: no
    discount); e : most samples from the steepest point to a fall's end; step : sample
    spacing (px); fall_end : slope fraction (1) where a fall ends; min_contrast : weakest
    accepted contrast (DN). Returns three (n,) float32 arrays: the edge's distance (px, NaN
    where none), the contrast (DN) and the width (px)."""
    n, m = prof.shape
    inf = np.float32(np.inf)
    nan = np.float32(np.nan)
    te_out = np.empty(n, np.float32)
    contrast_out = np.empty(n, np.float32)
    width_out = np.empty(n, np.float32)
    fe = np.float32(fall_end)
    half = np.float32(0.5)
    st = np.float32(step)
    mc = np.float32(min_contrast)
    use_weight = band > 0
    for i in range(n):
        best = inf
        jc = 0
        for j in range(1, m - 1):
            gj = g[i, j]
            if gj <= g[i, j - 1] and gj < g[i, j + 1]:
                if use_weight:
                    off = (np.float64(t[j]) - radius[i]) / band
                    w = np.float32(math.exp(-off * off)) if abs(off) <= 1.0 else np.float32(0.0)
                    s = gj * w if w > 0 else inf
                else:
                    s = gj
                if s < best:
                    best = s
                    jc = j
        gc = g[i, jc]
        has = best < inf and gc < 0
        if not has:
            gc = np.float32(-1.0)
        thr = fe * gc
        lo = -1
        for j in range(max(jc - e, 0), jc):
            if g[i, j] >= thr:
                lo = j
        if lo < 0:
            lo = jc - e
        hi = m
        for j in range(min(jc + e, m - 1), jc, -1):
            if g[i, j] >= thr:
                hi = j
        if hi >= m:
            hi = jc + e
        if lo < 0 or hi >= m:
            has = False
        lo = max(lo, 0)
        hi = min(hi, m - 1)
        c_in = prof[i, lo]
        c_out = prof[i, hi]
        contrast = c_in - c_out
        mid = half * (c_in + c_out)
        k = -1
        for j in range(lo, hi):
            if prof[i, j] > mid:
                k = j
        if k < 0:
            has = False
        k = min(max(k, 0), m - 2)
        a = prof[i, k]
        b = prof[i, k + 1]
        frac = (a - mid) / (a - b)
        if frac == frac:                       # NaN stays NaN, as numpy's clip keeps it
            frac = min(max(frac, np.float32(0.0)), np.float32(1.0))
        te = t[k] + st * frac
        if not contrast >= mc:
            has = False
        te_out[i] = te if has else nan
        contrast_out[i] = contrast
        width_out[i] = contrast / -gc
    return te_out, contrast_out, width_out


@njit(**_JIT)
def ray_samples(u, v, dx, dy, t0, step, m, width, height):
    """Where the samples along the rays fall in the image, and the window that holds them.

    u, v : the rays' origin (px); dx, dy : (n,) float32 their directions; t0 : distance of
    the first sample (px), step : spacing (px), m : samples per ray; width, height : the
    image's size (px). Returns t (m,) float32 distances (px), xs, ys (n, m) float32 sample
    coordinates relative to the window (px), in_image (n,) the rays whose samples all lie in
    the image, and the window x0, y0, x1, y1 (px; rows y0:y1, columns x0:x1)."""
    n = dx.shape[0]
    t = np.empty(m, np.float32)
    for j in range(m):
        t[j] = np.float32(t0 + step * j)
    xs = np.empty((n, m), np.float32)
    ys = np.empty((n, m), np.float32)
    in_image = np.empty(n, np.bool_)
    fu, fv = np.float32(u), np.float32(v)
    xmin = ymin = np.float32(np.inf)
    xmax = ymax = np.float32(-np.inf)
    for i in range(n):
        xl = yl = np.float32(np.inf)
        xh = yh = np.float32(-np.inf)
        for j in range(m):
            x = fu + dx[i] * t[j]
            y = fv + dy[i] * t[j]
            xs[i, j] = x
            ys[i, j] = y
            xl, xh, yl, yh = min(xl, x), max(xh, x), min(yl, y), max(yh, y)
        in_image[i] = xl >= 0 and xh <= width - 1 and yl >= 0 and yh <= height - 1
        xmin, xmax, ymin, ymax = min(xmin, xl), max(xmax, xh), min(ymin, yl), max(ymax, yh)
    x0, y0 = max(int(xmin) - 1, 0), max(int(ymin) - 1, 0)
    x1, y1 = min(int(xmax) + 3, width), min(int(ymax) + 3, height)
    for i in range(n):
        for j in range(m):
            xs[i, j] -= np.float32(x0)
            ys[i, j] -= np.float32(y0)
    return t, xs, ys, in_image, x0, y0, x1, y1


@njit(**_JIT)
def keep_edges(te, contrast, width, in_image, directions, u, v, tolerance, slack, min_points):
    """The edge points of the rays whose fall is no wider than ``tolerance`` times the
    median fall width plus ``slack`` (px; no limit with fewer than ``min_points`` falls).

    te, contrast, width : (n,) float32 from :func:`ray_edges`; in_image : (n,) bool;
    directions : (n, 2) float64 unit rays from (u, v) px. Returns points (n, 2) float64 px
    and contrast (n,) float32, NaN where a ray keeps no edge."""
    n = te.shape[0]
    ok = np.empty(n, np.bool_)
    widths = np.empty(n, np.float32)
    k = 0
    for i in range(n):
        ok[i] = math.isfinite(te[i]) and in_image[i]
        if ok[i] and math.isfinite(width[i]):
            widths[k] = width[i]
            k += 1
    limit = np.float32(np.inf)
    if k >= min_points:
        w = np.sort(widths[:k])
        limit = np.float32(tolerance * np.float64(w[k // 2]) + slack)
    pts = np.empty((n, 2))
    kept = np.empty(n, np.float32)
    for i in range(n):
        if ok[i] and width[i] <= limit:
            d = np.float64(te[i])
            pts[i, 0] = u + directions[i, 0] * d
            pts[i, 1] = v + directions[i, 1] * d
            kept[i] = contrast[i]
        else:
            pts[i, 0] = pts[i, 1] = np.nan
            kept[i] = np.float32(np.nan)
    return pts, kept


@njit(cache=True, nogil=True)
def _det3(a00, a01, a02, a10, a11, a12, a20, a21, a22):
    return (a00 * (a11 * a22 - a12 * a21) - a01 * (a10 * a22 - a12 * a20)
            + a02 * (a10 * a21 - a11 * a20))


@njit(**_JIT)
def circle_fit(points, iterations, min_points, floor_px, sigmas, mad_to_sigma):
    """Robust algebraic (Kasa) circle through the edge points (see ``edges.fit_circle``).

    points : (n, 2) float64 px, NaN rows ignored; iterations : most fits; min_points : fewest
    points of a fit; floor_px, sigmas, mad_to_sigma : the outlier rule
    ``|residual| <= max(floor_px, sigmas mad_to_sigma median|residual|)``. Returns (ok, cx,
    cy, r (px), inliers (n,) bool, rms (px)); ok False where no circle is fitted."""
    n = points.shape[0]
    fin = np.empty(n, np.bool_)
    x = np.empty(n)
    y = np.empty(n)
    rhs = np.empty(n)
    for i in range(n):
        fin[i] = math.isfinite(points[i, 0])
        x[i] = points[i, 0] if fin[i] else 0.0
        y[i] = points[i, 1] if fin[i] else 0.0
        rhs[i] = -(x[i] * x[i] + y[i] * y[i])
    use = fin.copy()
    res = np.zeros(n)
    cx = cy = r = 0.0
    if use.sum() < min_points:
        return False, cx, cy, r, use, 0.0
    for _ in range(iterations):
        sxx = sxy = sx = syy = sy = s1 = bx = by = b1 = 0.0
        for i in range(n):
            if use[i]:
                sxx += x[i] * x[i]
                sxy += x[i] * y[i]
                sx += x[i]
                syy += y[i] * y[i]
                sy += y[i]
                s1 += 1.0
                bx += x[i] * rhs[i]
                by += y[i] * rhs[i]
                b1 += rhs[i]
        det = _det3(sxx, sxy, sx, sxy, syy, sy, sx, sy, s1)
        big = max(abs(sxx), abs(sxy), abs(sx), abs(syy), abs(sy), abs(s1), 1e-300)
        if not abs(det) > 1e-12 * big ** 3:
            return False, cx, cy, r, use, 0.0
        d0 = _det3(bx, sxy, sx, by, syy, sy, b1, sy, s1) / det
        d1 = _det3(sxx, bx, sx, sxy, by, sy, sx, b1, s1) / det
        d2 = _det3(sxx, sxy, bx, sxy, syy, by, sx, sy, b1) / det
        cx, cy = -0.5 * d0, -0.5 * d1
        r2 = cx * cx + cy * cy - d2
        if not r2 > 0:
            return False, cx, cy, r, use, 0.0
        r = math.sqrt(r2)
        for i in range(n):
            res[i] = abs(math.hypot(x[i] - cx, y[i] - cy) - r)
        ru = np.sort(res[use])
        med = ru[len(ru) // 2]
        tol = max(floor_px, sigmas * mad_to_sigma * med)
        new = fin & (res <= tol)
        if new.sum() < min_points:
            return False, cx, cy, r, use, 0.0
        if np.array_equal(new, use):
            break
        use = new
    ss = 0.0
    for i in range(n):
        if use[i]:
            ss += res[i] * res[i]
    return True, cx, cy, r, use, math.sqrt(ss / use.sum())
