"""The pelvis path PS: round trips of the ball and their 5th-order polynomial fit.

Paper Sec. VI-A: the sagittal coordinate x of the ball (world x, docs/model.md, tray,
``x = R sin(theta)`` for the circular tray) over one round trip of the ball
(one end of the tray to the other and back) is fitted by a 5th-order polynomial
in the normalised phase ``s = (t - t_start) / T`` in [0, 1], ``T`` the round-trip
duration:

    PS(s) = a0 + a1 s + a2 s^2 + a3 s^3 + a4 s^4 + a5 s^5      (m)

Two forms:

* ``unconstrained``: ordinary least squares (the paper's ``fit``);
* ``periodic`` (default): least squares subject to PS(0) = PS(1) and
  PS'(0) = PS'(1), which a periodic gait with the locked-rail impact needs
  (docs/model.md, walker). Solved exactly in the null space of the two constraints.

Segmentation. Turning points are found on a median-filtered x with a hysteresis
(Schmitt trigger) of a fraction of the observed range, so that tracking noise,
single-frame glitches and small bounces at an end stop never count as a turn;
each turning time is then refined by a local cubic fit to the raw samples.
A turning point is "at an end" when it lies within ``end_tolerance`` of the
range of that end; a round trip runs from an end's turning point through the
other end's to the next turning point at the first end.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.polynomial import polynomial as P
from scipy.linalg import null_space
from scipy.signal import medfilt

from coretray_cli import defaults
from coretray_cli.errors import InputError
from coretray_cli.io.artifacts import Dataset, read_artifact
from coretray_cli.robust import MAD_TO_SIGMA

#: Order of the PS polynomial (paper Sec. VI-A).
PS_ORDER = 5
#: Hysteresis of the turning-point detector, as a fraction of the range of x.
DEFAULT_HYSTERESIS = defaults.PS_HYSTERESIS
#: A turning point within this fraction of the range from an end is "at" that end.
DEFAULT_END_TOLERANCE = defaults.PS_END_TOLERANCE
#: Median filter length (samples, odd) applied before turning-point detection.
DEFAULT_MEDIAN_WINDOW = 5
#: Band below a maximum (above a minimum), as a fraction of the adjacent swing,
#: of the samples used to refine the turning time by a local cubic.
DEFAULT_REFINE_BAND = 0.3
#: Degree of the local polynomial that refines a turning time.
REFINE_DEGREE = 3
#: Fewest samples a round trip needs for a 6-coefficient fit.
MIN_FIT_SAMPLES = 12

Form = Literal["periodic", "unconstrained"]
FORMS = defaults.PS_FORMS
STARTS = defaults.PS_STARTS
StartEnd = Literal["first", "front", "rear"]


@dataclass(frozen=True)
class TurningPoint:
    """A reversal of the ball's sagittal motion.

    ``time`` (s, refined), ``x`` (m, the raw sample at the extreme), ``kind``
    ``"max"`` (front end, largest x) or ``"min"`` (rear end), ``at_end`` whether it
    lies at that end of the tray (within the end tolerance of the range).
    """

    time: float
    x: float
    kind: str
    at_end: bool
    index: int


@dataclass(frozen=True)
class RoundTrip:
    """One round trip: from an end's turning point to the next one at the same end (s)."""

    index: int
    start_time: float
    end_time: float
    start_end: str      # "front" (starts at max x) or "rear" (starts at min x)

    @property
    def duration(self) -> float:
        return self.end_time - self.start_time


@dataclass(frozen=True)
class PSFit:
    """A fitted PS polynomial.

    ``coefficients`` (6,) ascending powers of s (m), ``covariance`` (6, 6) their
    estimated covariance (m^2; singular for the periodic form, whose coefficients
    lie on a 4-dimensional subspace), ``r_squared`` (1), ``rms_residual`` (m),
    ``dof`` the residual degrees of freedom.
    """

    coefficients: np.ndarray
    covariance: np.ndarray
    r_squared: float
    rms_residual: float
    dof: int
    form: str

    def __call__(self, s) -> np.ndarray:
        """PS(s) in m."""
        return P.polyval(np.asarray(s, float), self.coefficients)

    def derivative(self, s) -> np.ndarray:
        """dPS/ds in m (per unit phase) at the phases ``s``."""
        return P.polyval(np.asarray(s, float), P.polyder(self.coefficients))


def periodicity_constraints(order: int = PS_ORDER) -> np.ndarray:
    """Rows ``C`` with ``C a = [PS(1) - PS(0), PS'(1) - PS'(0)]`` for the ``order + 1``
    coefficients ``a``."""
    k = np.arange(order + 1, dtype=float)
    value = np.where(k > 0, 1.0, 0.0)                 # s^k at 1 minus at 0
    slope = np.where(k > 1, k, 0.0)                   # k s^(k-1) at 1 minus at 0
    return np.vstack([value, slope])


def fit_polynomial(s, x, form: Form = "periodic", order: int = PS_ORDER) -> PSFit:
    """Least-squares fit of ``x(s)`` (m) by a polynomial of ``order`` in ``s`` in [0, 1].

    ``form="periodic"`` imposes PS(0) = PS(1), PS'(0) = PS'(1) exactly by fitting
    in the null space ``N`` of the constraints (``a = N b``); its covariance is
    ``sigma^2 N (N^T V^T V N)^-1 N^T`` with ``sigma^2 = RSS / (n - 4)``.
    """
    _check_choice(form, FORMS, "form")
    s = np.asarray(s, float)
    x = np.asarray(x, float)
    V = P.polyvander(s, order)
    basis = np.eye(order + 1) if form == "unconstrained" else null_space(periodicity_constraints(order))
    A = V @ basis
    n, p = A.shape
    if n <= p:
        raise InputError(f"{n} samples cannot determine {p} free coefficients", field="x")
    b, *_ = np.linalg.lstsq(A, x, rcond=None)
    a = basis @ b
    if form == "periodic":
        # remove the rounding left in the constraint directions (a few ulp)
        C = periodicity_constraints(order)
        a = a - C.T @ np.linalg.solve(C @ C.T, C @ a)
    resid = x - V @ a
    rss = float(resid @ resid)
    dof = n - p
    sigma2 = rss / dof
    # covariance through the thin QR of A (better conditioned than A^T A)
    _, r = np.linalg.qr(A)
    rinv = np.linalg.solve(r, np.eye(p))
    cov = sigma2 * basis @ (rinv @ rinv.T) @ basis.T
    tss = float(np.sum((x - x.mean()) ** 2))
    r2 = 1.0 - rss / tss if tss > 0 else float("nan")
    return PSFit(coefficients=a, covariance=cov, r_squared=r2,
                 rms_residual=float(np.sqrt(rss / n)), dof=dof, form=form)


def _clean(t, x, source) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, float).ravel()
    x = np.asarray(x, float).ravel()
    if t.shape != x.shape:
        raise InputError(f"time has {t.size} samples but x has {x.size}", file=source, field="time")
    ok = np.isfinite(t) & np.isfinite(x)
    t, x = t[ok], x[ok]
    order = np.argsort(t, kind="stable")
    t, x = t[order], x[order]
    if t.size and np.any(np.diff(t) <= 0):
        raise InputError("time has repeated samples", file=source, field="time")
    return t, x


def _refine_time(t, x, y, k, kind, band, noise) -> float:
    """Time (s) where a local polynomial through the raw samples around extreme ``k`` is stationary.

    ``y`` is the median-filtered ``x``, ``band`` (m) the depth of the window below
    the extreme, ``noise`` (m) the robust scale of ``x - y``. A cubic (a quadratic
    on few samples) so that peaks made lopsided by a growing swing or a changing
    tilt are not biased; falls back to the sample time of the extreme.
    """
    sign = 1.0 if kind == "max" else -1.0
    level = sign * y[k] - band
    lo = k
    while lo > 0 and sign * y[lo - 1] >= level:
        lo -= 1
    hi = k
    while hi < len(y) - 1 and sign * y[hi + 1] >= level:
        hi += 1
    tt, xx = t[lo:hi + 1], x[lo:hi + 1]
    # glitches the median filter removed from y stay out of the fit
    keep = np.abs(xx - y[lo:hi + 1]) <= 5 * noise + 1e-9 * band
    if keep.sum() < 5:
        return float(t[k])
    tc, ts = tt.mean(), max(tt[-1] - tt[0], 1e-12) / 2
    u = (tt - tc) / ts
    deg = REFINE_DEGREE if keep.sum() >= 8 else 2
    for _ in range(3):
        c = P.polyfit(u[keep], xx[keep], deg)
        r = np.abs(xx - P.polyval(u, c))
        mad = MAD_TO_SIGMA * np.median(r[keep])
        new = r <= max(4 * mad, 1e-12 * band)
        if np.array_equal(new, keep) or new.sum() < 5:
            break
        keep = new
    dc, ddc = P.polyder(c), P.polyder(c, 2)
    roots = np.roots(dc[::-1]) if np.any(dc) else np.array([])
    roots = roots[np.abs(roots.imag) < 1e-9].real
    roots = roots[(roots >= -1) & (roots <= 1) & (sign * P.polyval(roots, ddc) < 0)]
    if roots.size == 0:
        return float(t[k])
    uk = (t[k] - tc) / ts
    return float(tc + ts * roots[np.argmin(np.abs(roots - uk))])


def find_turning_points(t, x, *, hysteresis: float = DEFAULT_HYSTERESIS,
                        end_tolerance: float = DEFAULT_END_TOLERANCE,
                        median_window: int = DEFAULT_MEDIAN_WINDOW,
                        refine_band: float = DEFAULT_REFINE_BAND,
                        source=None) -> list[TurningPoint]:
    """Turning points of the sagittal coordinate ``x(t)`` (s, m), in time order.

    A turn is declared when x (median-filtered over ``median_window`` samples)
    has moved back from its running extreme by ``hysteresis`` times its range
    (1st to 99th percentile). An extreme at the start of the data that x never
    approached (the data begin there) is not a turn. A turn lies at an end when it is
    within ``end_tolerance`` (fraction of the range) of it; its time is refined by
    a local cubic over the samples within ``refine_band`` (fraction of the adjacent
    swing) of the extreme. ``source`` is the file named in errors.
    """
    t, x = _clean(t, x, source)
    if t.size < 3:
        return []
    w = int(median_window)
    w = max(1, w if w % 2 else w + 1)
    y = medfilt(np.pad(x, w // 2, mode="edge"), w)[w // 2: w // 2 + x.size] if w > 1 else x.copy()
    lo, hi = np.percentile(y, [1, 99])
    span = hi - lo
    if not span > 0:
        return []
    delta = hysteresis * span
    found: list[tuple[int, str]] = []
    imax = imin = 0
    trend = 0
    for i in range(1, y.size):
        if trend >= 0 and y[i] > y[imax]:
            imax = i
        if trend <= 0 and y[i] < y[imin]:
            imin = i
        if trend >= 0 and y[imax] - y[i] >= delta:
            found.append((imax, "max"))
            trend, imin = -1, i
        elif trend <= 0 and y[i] - y[imin] >= delta:
            found.append((imin, "min"))
            trend, imax = 1, i
    if found:
        k0, kind0 = found[0]
        sign = 1.0 if kind0 == "max" else -1.0
        if not np.any(sign * (y[k0] - y[:k0 + 1]) >= 0.05 * span):
            found = found[1:]          # the data start at this extreme: not a turn
    noise = MAD_TO_SIGMA * float(np.median(np.abs(x - y)))
    out = []
    levels = [y[k] for k, _ in found]
    for j, (k, kind) in enumerate(found):
        # window depth: a fraction of the smaller adjacent swing
        swings = [abs(levels[j] - levels[i]) for i in (j - 1, j + 1) if 0 <= i < len(found)]
        band = refine_band * (min(swings) if swings else span)
        at_end = (y[k] >= hi - end_tolerance * span) if kind == "max" else (y[k] <= lo + end_tolerance * span)
        out.append(TurningPoint(time=_refine_time(t, x, y, k, kind, band, noise), x=float(x[k]),
                                kind=kind, at_end=bool(at_end), index=int(k)))
    return out


def find_round_trips(turning_points: list[TurningPoint], start: StartEnd = "first") -> list[RoundTrip]:
    """Round trips from the list ``turning_points`` (see :func:`find_turning_points`).

    A round trip is three consecutive turning points all at an end: end A, end B,
    end A. ``start`` picks the end a round trip begins at: ``"front"`` (max x),
    ``"rear"`` (min x) or ``"first"``, whichever end begins the earliest round trip.
    Consecutive round trips share their end points.
    """
    _check_choice(start, STARTS, "start")
    triples = []
    tp = turning_points
    for i in range(len(tp) - 2):
        if tp[i].at_end and tp[i + 1].at_end and tp[i + 2].at_end:
            triples.append(i)
    if not triples:
        return []
    want = {"front": "max", "rear": "min", "first": tp[triples[0]].kind}[start]
    trips = []
    for i in triples:
        if tp[i].kind == want:
            trips.append(RoundTrip(index=len(trips), start_time=tp[i].time, end_time=tp[i + 2].time,
                                   start_end="front" if want == "max" else "rear"))
    return trips


@dataclass
class PSResult:
    """Outcome of :func:`extract_ps`: the fit, the chosen round trip and all found."""

    fit: PSFit
    cycle_index: int
    round_trips: list[RoundTrip]
    turning_points: list[TurningPoint]
    time: np.ndarray        # s, the selected samples
    s: np.ndarray           # 1, normalised phase of those samples
    x: np.ndarray           # m, their sagittal coordinate
    source: str = ""
    hysteresis: float = DEFAULT_HYSTERESIS
    end_tolerance: float = DEFAULT_END_TOLERANCE

    @property
    def cycle(self) -> RoundTrip:
        return self.round_trips[self.cycle_index]

    @property
    def cycle_duration(self) -> float:
        """Duration of the chosen round trip (s)."""
        return self.cycle.duration

    def datasets(self) -> dict[str, Dataset]:
        """The ``fit-ps`` artifact's datasets."""
        rt, tp = self.round_trips, self.turning_points
        return {
            "coefficients": Dataset(self.fit.coefficients, "m",
                                    "PS(s) = sum_k a_k s^k, ascending powers of s in [0, 1]"),
            "coefficient_covariance": Dataset(self.fit.covariance, "m^2",
                                              "estimated covariance of the coefficients"),
            "cycle_duration": Dataset(self.cycle_duration, "s", "duration of the fitted round trip"),
            "r_squared": Dataset(self.fit.r_squared, "1", "coefficient of determination"),
            "rms_residual": Dataset(self.fit.rms_residual, "m", "RMS of x - PS(s)"),
            "time": Dataset(self.time, "s", "times of the fitted samples"),
            "s": Dataset(self.s, "1", "normalised phase of the fitted samples"),
            "x": Dataset(self.x, "m", "sagittal coordinate (world x) of the fitted samples"),
            "x_fit": Dataset(self.fit(self.s), "m", "PS(s) at the fitted samples"),
            "round_trips/start_time": Dataset(np.array([r.start_time for r in rt]), "s"),
            "round_trips/end_time": Dataset(np.array([r.end_time for r in rt]), "s"),
            "round_trips/start_end": Dataset(np.array([r.start_end for r in rt], dtype=object), "text",
                                             "end each round trip starts at (front = max x)"),
            "turning_points/time": Dataset(np.array([p.time for p in tp]), "s"),
            "turning_points/x": Dataset(np.array([p.x for p in tp]), "m"),
            "turning_points/kind": Dataset(np.array([p.kind for p in tp], dtype=object), "text"),
            "turning_points/at_end": Dataset(np.array([p.at_end for p in tp], dtype=bool), "1"),
        }

    def attrs(self) -> dict:
        """The ``fit-ps`` artifact's attributes."""
        return {"form": self.fit.form, "cycle_index": self.cycle_index,
                "cycle_start_time": self.cycle.start_time, "cycle_end_time": self.cycle.end_time,
                "start_end": self.cycle.start_end, "n_round_trips": len(self.round_trips),
                "order": PS_ORDER, "hysteresis": self.hysteresis,
                "end_tolerance": self.end_tolerance}


def extract_ps(t, x, *, cycle: int | None = None, form: Form = "periodic",
               start: StartEnd = "first", hysteresis: float = DEFAULT_HYSTERESIS,
               end_tolerance: float = DEFAULT_END_TOLERANCE,
               median_window: int = DEFAULT_MEDIAN_WINDOW, source=None) -> PSResult:
    """Segment ``x(t)`` (s, m) into round trips and fit PS to one of them.

    Parameters
    ----------
    t, x : sample times (s) and the ball's sagittal coordinate (m).
    cycle : 0-based index of the round trip to fit (default: the first complete one).
    form : "periodic" or "unconstrained" (see the module docstring).
    start : end a round trip starts at: "first", "front" (max x) or "rear".
    hysteresis, end_tolerance, median_window : of the turning points, see
        :func:`find_turning_points`.
    source : the file the samples came from (named in errors).

    Raises :class:`InputError` on an option outside its range, when no complete
    round trip is found or when ``cycle`` is out of range.
    """
    check_options(form, start, hysteresis, end_tolerance)
    t, x = _clean(t, x, source)
    tps = find_turning_points(t, x, hysteresis=hysteresis, end_tolerance=end_tolerance,
                              median_window=median_window, source=source)
    trips = find_round_trips(tps, start)
    if not trips:
        n_end = sum(p.at_end for p in tps)
        raise InputError(
            f"no complete round trip (end to end and back) of the ball in x(t): found "
            f"{len(tps)} turning point(s), {n_end} of them at an end; a round trip needs "
            f"three consecutive ones at alternating ends", file=source, field="ball_position")
    k = 0 if cycle is None else int(cycle)
    if not 0 <= k < len(trips):
        raise InputError(f"round trip {k} requested but {len(trips)} found (indices 0 to "
                         f"{len(trips) - 1})", file=source, field="cycle")
    rt = trips[k]
    sel = (t >= rt.start_time) & (t <= rt.end_time)
    ts, xs = t[sel], x[sel]
    if ts.size < MIN_FIT_SAMPLES:
        raise InputError(f"round trip {k} has only {ts.size} samples; the fit needs at least "
                         f"{MIN_FIT_SAMPLES}", file=source, field="ball_position")
    s = (ts - rt.start_time) / rt.duration
    fit = fit_polynomial(s, xs, form)
    return PSResult(fit=fit, cycle_index=k, round_trips=trips, turning_points=tps,
                    time=ts, s=s, x=xs, source="" if source is None else str(source),
                    hysteresis=hysteresis, end_tolerance=end_tolerance)


#: The command-line options of :func:`check_options`' parameters (named in their errors).
OPTION_NAMES = {"form": "--form", "start": "--start", "hysteresis": "--hysteresis",
                "end_tolerance": "--end-tolerance"}


def _check_choice(value: str, choices: tuple[str, ...], field: str) -> None:
    if value not in choices:
        raise InputError(f"{value!r} is not one of {', '.join(choices)}", field=field)


def check_options(form: str, start: str, hysteresis: float, end_tolerance: float,
                  names: dict[str, str] | None = None) -> None:
    """Refuse (:class:`InputError`) a ``form`` or ``start`` end that does not exist, a
    ``hysteresis`` outside (0, 1) or an ``end_tolerance`` outside (0, 0.5) (fractions of
    the range of x); ``names`` maps the parameters to the names the error gives
    (default: themselves)."""
    name = (names or {}).get
    _check_choice(form, FORMS, name("form", "form"))
    _check_choice(start, STARTS, name("start", "start"))
    if not 0 < hysteresis < 1:
        raise InputError("must be between 0 and 1 (a fraction of the range of x)",
                         field=name("hysteresis", "hysteresis"))
    if not 0 < end_tolerance < 0.5:
        raise InputError("must be between 0 and 0.5 (a fraction of the range of x)",
                         field=name("end_tolerance", "end_tolerance"))


def read_sagittal(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Time (s) and world x of the ball (m) from the ``track`` or ``simulate-tray`` artifact
    at ``path``.

    Frames flagged ``found = false`` (and non-finite samples) are left out.
    """
    art = read_artifact(path, ("track", "simulate-tray"), required=["time", "ball_position"])
    t = np.asarray(art["time"], float).ravel()
    pos = np.asarray(art["ball_position"], float)
    if pos.ndim != 2 or pos.shape[1] != 3 or pos.shape[0] != t.size:
        raise InputError(f"expected shape ({t.size}, 3), got {pos.shape}", file=path,
                         field="ball_position")
    x = pos[:, 0].copy()
    x[~art.found_mask(t.size)] = np.nan
    if np.count_nonzero(np.isfinite(x)) < MIN_FIT_SAMPLES:
        raise InputError("too few frames with the ball found", file=path, field="ball_position")
    return t, x


def run_fit_ps(path: str | Path, *, cycle: int | None = None, form: Form = "periodic",
               start: StartEnd = "first", hysteresis: float = DEFAULT_HYSTERESIS,
               end_tolerance: float = DEFAULT_END_TOLERANCE) -> PSResult:
    """The ``fit-ps`` stage on the artifact at ``path``: ``cycle``, ``form``, ``start``,
    ``hysteresis`` and ``end_tolerance`` as for :func:`extract_ps`, checked first
    (InputError naming the command-line option)."""
    check_options(form, start, hysteresis, end_tolerance, OPTION_NAMES)
    t, x = read_sagittal(path)
    return extract_ps(t, x, cycle=cycle, form=form, start=start, hysteresis=hysteresis,
                      end_tolerance=end_tolerance, source=path)
