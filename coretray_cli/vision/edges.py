"""The ball's outline from image gradients, to sub-pixel accuracy, whatever the light.

A colour mask cuts the ball where its shaded limb falls below the mask's brightness floor,
and the outline it gives is then not the ball's. Here the outline is found along rays from
a predicted centre in a **chroma image** ``c = w . (B, G, R)`` of linear light (the camera's
tone curve undone), with ``w`` the ball's colour direction with the grey removed
(``w . (1, 1, 1) = 0``): the grey floor, the dark plate, shadows and white highlights have
c near 0, the ball has c > 0 however dimly it is lit. In linear light c is linear in the
ball's coverage of a pixel, ``c = a c_ball + (1 - a) c_floor``, so the ball's limb is where
c crosses the middle of its levels inside and outside the limb. That holds for any
symmetric blur (optics, pixel area, demosaicing) and, for the mid-exposure outline, under
motion blur at constant velocity, which spreads the edge into a ramp as long as the motion.

Along each ray (:meth:`EdgeFinder.find`): the falls of c are the minima of its smoothed
derivative; the steepest within a band around the expected outline is taken; it extends on
both sides until its slope has eased, and c just beyond its two ends gives the inside and
outside levels; the edge is the crossing of their midpoint, interpolated between samples.
A fall much wider than the limb's at that ray angle is shading merged with the limb (where
the terminator meets it) and gives no point; so does a weak one (a limb as dark as what
lies behind it) or one off the band (a glint, a distractor, an occluder's edge).
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass

import cv2
import numpy as np

from coretray_cli.config.camera import BallColour
from coretray_cli.vision.kernels import chroma_image, circle_fit, keep_edges, ray_edges, ray_samples

#: Rays cast around the predicted centre (1): 5.6 deg apart, a point every ~4 px of a
#: 40 px ball's outline and a resolution of 1.6 % in the visible fraction.
N_RAYS = 64
#: Spacing of the samples along a ray (px): half a pixel, so that the linear interpolation
#: of the midpoint crossing stays inside the transition of a 0.7 px blur.
RAY_STEP_PX = 0.5
#: Standard deviation of the Gaussian whose derivative gives the slope of c along a ray
#: (px): it averages the noise over about a pixel and a half, and does not merge the dark
#: limb's fall with the terminator's a few pixels inside it.
DERIVATIVE_SIGMA_PX = 0.6
#: A fall ends where its slope has eased to this fraction (1) of its steepest: beyond two
#: standard deviations of a Gaussian blur, and before most of the shading inside the limb.
FALL_END = 0.15
#: Weakest accepted edge contrast (DN of linear light, 0..255 scale): four standard
#: deviations of 4 DN sensor noise where the sRGB curve is as steep as at a dark limb.
MIN_CONTRAST_DN = 3.0
#: A fall wider than this multiple (1) of the median width of the falls found around the
#: ball, plus WIDTH_SLACK_PX (px), is not the limb's.
WIDTH_TOLERANCE = 1.6
WIDTH_SLACK_PX = 1.0
#: Fewest edge points a circle or a width model is fitted to (1).
MIN_POINTS = 8


def chroma_weights(colour: BallColour) -> np.ndarray:
    """w (3,) over (B, G, R): the unit chroma direction of the hue in the middle of the
    ball's HSV range ``colour``, with the grey removed (w . (1, 1, 1) = 0)."""
    lo, hi = colour.hsv_lower[0], colour.hsv_upper[0]
    mid = (lo + hi) / 2 if lo <= hi else ((lo + hi + 180) / 2) % 180
    r, g, b = colorsys.hsv_to_rgb(mid / 180.0, 1.0, 1.0)
    w = np.array([b, g, r]) - (r + g + b) / 3
    return w / np.linalg.norm(w)


def linear_light_table(response: str) -> np.ndarray:
    """Linear light (0..255 scale, float32) of each 8-bit value for a camera response
    (tone curve): ``srgb`` (webcams, the IEC 61966-2-1 curve) or ``linear``."""
    x = np.arange(256) / 255.0
    if response == "linear":
        return (255.0 * x).astype(np.float32)
    lin = np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4)
    return (255.0 * lin).astype(np.float32)


@dataclass
class Edges:
    """Edge points found along rays from ``centre`` (px).

    points : (n_rays, 2) px, NaN where the ray found no edge.
    contrast : (n_rays,) inside minus outside level of c (DN), NaN where no edge.
    width : (n_rays,) width of the fall, contrast over steepest slope (px).
    in_image : (n_rays,) the ray's samples lay inside the image.
    unsharp : (n_rays,) the ray found a fall too wide to locate (a dark limb merged with
    its shading, see :meth:`EdgeFinder._select`): the ball is there, its edge is not
    measured; None while the profiles are not yet selected.
    """

    centre: np.ndarray
    points: np.ndarray
    contrast: np.ndarray
    width: np.ndarray
    in_image: np.ndarray
    profiles: np.ndarray | None = None        # (n_rays, samples) c along the rays, DN
    distances: np.ndarray | None = None       # (samples,) px from the centre
    unsharp: np.ndarray | None = None

    @property
    def valid(self) -> np.ndarray:
        """Rays that found an edge (n_rays,)."""
        return np.isfinite(self.points[:, 0])


class EdgeFinder:
    """Sub-pixel edges of the ball along rays in the linear-light chroma image of its colour.

    response : the camera's tone curve, undone before the chroma is formed (``srgb`` or
    ``linear``); n_rays : rays around the centre; step : sample spacing along them (px).
    """

    def __init__(self, colour: BallColour, response: str = "srgb", n_rays: int = N_RAYS,
                 step: float = RAY_STEP_PX):
        self.w = chroma_weights(colour)
        self._w32 = self.w.astype(np.float32)
        self._table = linear_light_table(response)
        ang = 2 * np.pi * np.arange(n_rays) / n_rays
        self.directions = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        self._dx = self.directions[:, 0].astype(np.float32)
        self._dy = self.directions[:, 1].astype(np.float32)
        self.step = step
        # derivative of a Gaussian along the samples, in DN per px of c
        s = DERIVATIVE_SIGMA_PX / step
        k = np.arange(-int(np.ceil(3 * s)), int(np.ceil(3 * s)) + 1)
        gauss = np.exp(-0.5 * (k / s) ** 2)
        deriv = -k * gauss
        deriv /= -np.sum(k * deriv) * step          # unit response to a unit-slope ramp
        self._deriv = deriv[::-1].astype(np.float32)      # (filter2D correlates)

    def chroma(self, bgr: np.ndarray) -> np.ndarray:
        """The chroma image c = w . (B, G, R) (float32, DN of linear light) of a BGR image
        ``bgr`` (H,W,3, uint8), the tone curve undone by table lookup (compiled:
        :func:`~coretray_cli.vision.kernels.chroma_image`)."""
        return chroma_image(bgr, self._table, self._w32)

    def find(self, frame: np.ndarray, centre: np.ndarray, radius: float, reach: float,
             band: float | None = None) -> Edges:
        """Edges in ``frame`` (BGR, uint8) along the rays from ``centre`` (px), sampled from
        ``radius - reach`` to ``radius + reach`` px: on each ray the steepest fall or, given
        ``band`` (px), the steepest within ``band`` of ``radius`` after discounting by a
        Gaussian of its distance from ``radius`` (standard deviation band / sqrt 2)."""
        h, w = frame.shape[:2]
        n = len(self.directions)
        u, v = float(centre[0]), float(centre[1])
        t0 = max(radius - reach, 1.0)
        m = int(np.ceil((radius + reach - t0) / self.step)) + 1
        t, xs, ys, in_image, x0, y0, x1, y1 = ray_samples(u, v, self._dx, self._dy, t0, self.step, m, w, h)
        if x1 - x0 < 2 or y1 - y0 < 2 or not in_image.any():
            nan = np.full(n, np.nan)
            return Edges(np.array([u, v]), np.full((n, 2), np.nan), nan, nan, in_image, unsharp=np.zeros(n, bool))
        roi = self.chroma(frame[y0:y1, x0:x1])
        prof = cv2.remap(roi, xs, ys, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        edges = Edges(np.array([u, v]), None, None, None, in_image, prof, t)
        return self._select(edges, radius, band, reach - (band or 0.0))

    def reselect(self, edges: Edges, circle: "CircleFit", band: float) -> Edges:
        """The edges along the same rays (no new samples) within ``band`` px of where each
        ray meets ``circle`` (a better prediction of the outline than the one they were
        sampled around)."""
        o = circle.centre - edges.centre
        along = self.directions @ o
        disc = along * along - (o @ o) + circle.radius ** 2
        expected = along + np.sqrt(np.maximum(disc, 0.0))
        reach = float(edges.distances[-1] - edges.distances[0]) / 2
        return self._select(edges, expected, band, max(reach - band, band))

    def _select(self, edges: Edges, expected, band: float | None, half_extent: float) -> Edges:
        """Edge points of the sampled profiles (see :meth:`_locate`), the fall widths checked: a fall
        wider than WIDTH_TOLERANCE times the median width of the rays' falls plus WIDTH_SLACK_PX
        gives no point (:func:`~coretray_cli.vision.kernels.keep_edges`). Blur and motion blur
        widen every limb fall alike or along the motion, by less than that; where the
        terminator meets the limb, the fall is the shading's, several times wider. Such a
        ray is marked ``unsharp``: the ball's outline is there (an occluder leaves no fall
        near it), but where exactly is not measured."""
        te, contrast, width = self._locate(edges.profiles, edges.distances, expected, band, half_extent)
        u, v = edges.centre
        pts, kept = keep_edges(te, contrast, width, edges.in_image, self.directions, float(u), float(v),
                               WIDTH_TOLERANCE, WIDTH_SLACK_PX, MIN_POINTS)
        unsharp = np.isfinite(te) & edges.in_image & ~np.isfinite(pts[:, 0])
        return Edges(edges.centre, pts, kept, width, edges.in_image, edges.profiles, edges.distances, unsharp)

    def _locate(self, prof: np.ndarray, t: np.ndarray, radius, band: float | None,
                half_extent: float):
        """Edge distance (px, NaN if none), contrast (DN) and fall width (px) along each
        profile (rays x samples; see the module's docstring). A fall's ends are looked for
        at most ``half_extent`` px from its steepest point; past that, c there is its level.

        On each ray: the falls are the local minima of the smoothed derivative g; the
        steepest is taken (given ``band``, after discounting g by exp(-off^2), off the
        distance from the expected outline ``radius`` (px: one, or one per ray) over
        ``band``, zero beyond it); its ends are the nearest samples on each side where g has
        eased to FALL_END of its steepest; the edge is the last sample above the middle of
        the two ends' levels, interpolated to the crossing; contrast below MIN_CONTRAST_DN
        gives none. The loop is compiled (:func:`~coretray_cli.vision.kernels.ray_edges`).
        """
        g = cv2.filter2D(prof, -1, self._deriv[None, :], borderType=cv2.BORDER_REPLICATE)
        r = np.asarray(radius, np.float64)
        r = np.full(len(prof), float(r)) if r.ndim == 0 else np.ascontiguousarray(r)
        e = max(int(round(half_extent / self.step)), 1)
        return ray_edges(prof, g, t, r, float(band or 0.0), e, self.step, FALL_END, MIN_CONTRAST_DN)


@dataclass
class CircleFit:
    """A circle fitted to edge points in the image: centre (px), radius (px), inlier mask
    over the rays, rms distance of the inliers from the circle (px)."""

    centre: np.ndarray
    radius: float
    inliers: np.ndarray
    rms_px: float


#: Inliers of the image circle lie within this many robust standard deviations...
CIRCLE_OUTLIER_SIGMAS = 3.0
#: ... or this close (px) to it: edge points scatter by ~0.3 px, and off the optical axis
#: a sphere's outline departs from a circle by up to ~0.7 px here.
CIRCLE_FLOOR_PX = 1.0
#: Median absolute deviation -> standard deviation of a normal distribution (1).
MAD_TO_SIGMA = 1.4826


def fit_circle(points: np.ndarray, iterations: int = 3) -> CircleFit | None:
    """Robust algebraic (Kasa) circle through edge points (n, 2) px (NaN rows ignored):
    outliers beyond ``max(CIRCLE_FLOOR_PX, CIRCLE_OUTLIER_SIGMAS x MAD_TO_SIGMA x median
    |residual|)`` are dropped and the circle refitted, in at most ``iterations`` fits. None
    with fewer than MIN_POINTS. Each fit solves the 3x3 normal equations of
    ``x^2 + y^2 + D x + E y + F = 0`` by Cramer's rule (compiled:
    :func:`~coretray_cli.vision.kernels.circle_fit`)."""
    ok, cx, cy, r, use, rms = circle_fit(np.ascontiguousarray(points, dtype=np.float64), iterations, MIN_POINTS,
                                         CIRCLE_FLOOR_PX, CIRCLE_OUTLIER_SIGMAS, MAD_TO_SIGMA)
    return CircleFit(np.array([cx, cy]), float(r), use, float(rms)) if ok else None


def fit_circle_known_radius(points: np.ndarray, radius: float, centre: np.ndarray,
                            iterations: int = 8) -> CircleFit | None:
    """Robust circle of a given radius (px) through points (n, 2) px from a first centre
    (px), by Gauss-Newton with the outlier rule of :func:`fit_circle`: a part of an outline
    (the lit arc of a blob, the visible arc of a half-hidden ball) fixes its circle's centre
    once the radius is known. iterations : most Gauss-Newton steps (the outliers are
    dropped from the third on)."""
    pts = np.asarray(points, float)
    use = np.isfinite(pts[:, 0])
    if use.sum() < MIN_POINTS:
        return None
    c = np.asarray(centre, float).copy()
    for it in range(iterations):
        d = pts - c
        dist = np.hypot(d[:, 0], d[:, 1])
        res = dist - radius
        J = -d / np.maximum(dist, 1e-9)[:, None]
        Ju, ru = J[use], res[use]
        A = Ju.T @ Ju
        if abs(np.linalg.det(A)) < 1e-9:
            return None
        c = c - np.linalg.solve(A, Ju.T @ ru)
        if it >= 2:
            d = pts - c
            res = np.abs(np.hypot(d[:, 0], d[:, 1]) - radius)
            with np.errstate(invalid="ignore"):
                tol = max(CIRCLE_FLOOR_PX, CIRCLE_OUTLIER_SIGMAS * MAD_TO_SIGMA * float(np.median(res[use])))
                new = res <= tol
            if new.sum() < MIN_POINTS:
                return None
            if np.array_equal(new, use):
                break
            use = new
    d = pts - c
    res = np.abs(np.hypot(d[:, 0], d[:, 1]) - radius)
    return CircleFit(c, float(radius), use, float(np.sqrt(np.mean(res[use] ** 2))))


#: Half-width (px) of the band around the outline expected from the previous pass in which
#: a refining pass looks for the limb: the circle's own error (< 0.5 px) plus the departure
#: of an off-axis sphere's outline from a circle (up to 0.7 px here).
OUTLINE_BAND_PX = 1.5
#: Samples beyond the band on each side of a ray (px): the fall's two ends and the levels
#: past them, two blur widths.
LEVEL_MARGIN_PX = 4.0
#: A refining pass is repeated while the circle's centre still moves by more than this (px).
SETTLED_PX = 0.5


@dataclass
class OutlineFit:
    """The ball's outline in one frame: the edge points of the last pass along rays from
    its centre (px; NaN where none) and the robust circle through them."""

    edges: Edges
    circle: CircleFit

    @property
    def points(self) -> np.ndarray:
        """The inlier edge points (n, 2) px."""
        return self.edges.points[self.circle.inliers]

    @property
    def coverage(self) -> float:
        """Fraction of the rays (equally spaced in angle about the centre) whose edge point
        lies on the circle (1): the visible fraction of the outline's arc."""
        inl = self.circle.inliers
        return np.count_nonzero(inl) / len(inl)


def fit_outline(finder: EdgeFinder, frame: np.ndarray, centre: np.ndarray, radius: float,
                uncertainty: float, blur: float = 0.0, refine: int = 2) -> OutlineFit | None:
    """The ball's outline near a predicted circle: centre (px) and radius (px).

    finder : the :class:`EdgeFinder` of the ball's colour; frame : the BGR image (uint8).
    uncertainty : how far (px) the outline may lie from the predicted circle; blur : the
    expected motion blur (px), which widens the falls; refine : passes in a band of
    OUTLINE_BAND_PX around the circle of the previous pass; the first re-reads the same
    samples, further ones sample anew around the new centre (stopping once the centre has
    settled). None if no circle can be fitted.
    """
    margin = LEVEL_MARGIN_PX + 0.5 * blur
    edges = finder.find(frame, centre, radius, uncertainty + margin, band=uncertainty)
    circle = fit_circle(edges.points)
    for i in range(refine):
        if circle is None:
            return None
        settled = float(np.hypot(*(circle.centre - edges.centre))) < SETTLED_PX
        if i == 0 and settled and abs(circle.radius - radius) < SETTLED_PX:
            break                     # the prediction was right: the band held the outline
        if i == 0:
            edges = finder.reselect(edges, circle, OUTLINE_BAND_PX)
        else:
            if settled:
                break
            edges = finder.find(frame, circle.centre, circle.radius, OUTLINE_BAND_PX + margin,
                                band=OUTLINE_BAND_PX)
        circle = fit_circle(edges.points)
    return None if circle is None else OutlineFit(edges, circle)
