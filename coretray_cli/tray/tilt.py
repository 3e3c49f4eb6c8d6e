"""The prescribed tray tilt phi(t): hall counts, tilt logs and smoothing.

The tilt motor's hall sensor gives ``phi = 2 pi counts / (counts_per_motor_rev *
gear_ratio)`` (docs/model.md, tray): a staircase of 2 pi / 6336 rad = 0.057 deg steps for
the paper's 24 counts and 264:1 gearbox, plus timing noise. The dynamics need
phidot and phiddot and are very sensitive to phi, so :class:`SmoothTilt` fits a
**quintic smoothing spline**: the B-spline ``s(t)`` (degree 5, uniform knots
every ``1 / (5 f_c)``) minimising

    sum_i (phi_i - s(t_i))^2 + lambda * integral (s''')^2 dt,
    lambda = 1 / (dt_mean (2 pi f_c)^6).

For evenly spaced samples this is a zero-phase low-pass filter with gain
``1 / (1 + (f / f_c)^6)`` (-6 dB at the cutoff ``f_c``, default 3 Hz; the tests
check this response). The ball's swing is near 0.35 Hz and the tilt that pumps
it near 0.7 Hz, which pass with a gain error below 2e-4; quantisation steps
and noise, broadband up to the Nyquist frequency, are removed before they are
differentiated twice. A higher ``f_c`` keeps sharper tilt manoeuvres, at the
price of more noise in phiddot (and more integrator steps).

Bias: polynomials of degree <= 2 are in the penalty's null space, so a
constant, linear or uniformly accelerating tilt is reproduced exactly; the
0.01 deg offsets that matter to theta are never introduced by smoothing. At the
two ends a smoothing spline's natural boundary conditions (s''' = s'''' = 0)
would bias phiddot over the first and last ~0.1 s, so before fitting the
record is extended by ``1 / f_c`` at each end with the cubic least-squares fit
to its first / last ``1 / f_c`` seconds; the extension is only a boundary
condition (evaluation is clamped to the recorded interval). The spline also
yields the casadi functions the integrator evaluates, so phi, phidot and
phiddot in the simulation are exactly the smoothed ones.
"""

from __future__ import annotations

import csv
import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional, Protocol

import casadi as ca
import h5py
import numpy as np
import scipy.sparse as sp
from scipy.interpolate import BSpline, PPoly, make_interp_spline
from scipy.sparse.linalg import spsolve

from coretray_cli import defaults
from coretray_cli.errors import InputError

#: Default cutoff of the tilt smoothing (Hz): the swing (~0.35 Hz) and the pumping tilt
#: (~0.7 Hz) pass with a gain error below 2e-4, hall steps and noise do not.
DEFAULT_CUTOFF_HZ = defaults.TILT_CUTOFF_HZ
#: Degree of the smoothing spline (phiddot is C2, smooth for the integrator).
DEGREE = 5
#: Order of the derivative penalised by the smoothing spline.
PENALTY_ORDER = 3


def counts_to_phi(counts: Any, hall: Any) -> np.ndarray:
    """Tilt phi (rad) from hall counts: ``2 pi counts / (counts_per_motor_rev gear_ratio)``."""
    return np.asarray(counts, dtype=float) * hall.rad_per_count


def phi_to_counts(phi: Any, hall: Any, quantize: bool = True) -> np.ndarray:
    """Hall counts for a tilt phi (rad) with the config's ``hall`` section; rounded to whole
    counts (int64) unless ``quantize=False``."""
    counts = np.asarray(phi, dtype=float) / hall.rad_per_count
    return np.rint(counts).astype(np.int64) if quantize else counts


class TiltInput(Protocol):
    """A prescribed tilt: vectorised phi (rad), phidot (rad/s), phiddot (rad/s^2) of t (s)."""

    def phi(self, t: Any) -> np.ndarray: ...

    def phi_dot(self, t: Any) -> np.ndarray: ...

    def phi_ddot(self, t: Any) -> np.ndarray: ...


class TiltSpline:
    """A tilt given by a scipy B-spline ``phi(t)`` on ``[t_start, t_end]`` (s, rad).

    Evaluation is clamped to the interval (constant outside). :meth:`casadi_functions`
    returns casadi B-spline Functions of t for phi, phidot and phiddot.
    """

    def __init__(self, spline: BSpline, t_start: Optional[float] = None,
                 t_end: Optional[float] = None):
        self.spline = spline
        self.t_start = float(spline.t[spline.k]) if t_start is None else float(t_start)
        self.t_end = float(spline.t[-spline.k - 1]) if t_end is None else float(t_end)
        self._d1 = spline.derivative(1)
        self._d2 = spline.derivative(2)

    @classmethod
    def from_profile(cls, tilt: TiltInput, t_start: float, t_end: float,
                     dt: float = 1e-3) -> "TiltSpline":
        """Interpolate any tilt input by a quintic spline through samples every ``dt`` (s)
        from ``t_start`` to ``t_end`` (s).

        The interpolation error in phiddot is O(dt^4) (below 1e-9 relative for
        tilt motions of a few Hz at the default 1 ms).
        """
        n = max(int(math.ceil((t_end - t_start) / dt)) + 1, 8)
        t = np.linspace(t_start, t_end, n)
        return cls(make_interp_spline(t, np.asarray(tilt.phi(t), dtype=float), k=DEGREE))

    def _clamp(self, t: Any) -> np.ndarray:
        return np.clip(np.asarray(t, dtype=float), self.t_start, self.t_end)

    def phi(self, t: Any) -> np.ndarray:
        """Tilt phi(t) (rad)."""
        return self.spline(self._clamp(t))

    def phi_dot(self, t: Any) -> np.ndarray:
        """Tilt rate phidot(t) (rad/s)."""
        return self._d1(self._clamp(t))

    def phi_ddot(self, t: Any) -> np.ndarray:
        """Tilt acceleration phiddot(t) (rad/s^2)."""
        return self._d2(self._clamp(t))

    @functools.cached_property
    def _casadi(self) -> tuple[ca.Function, ca.Function, ca.Function]:
        out = []
        for name, s in (("phi", self.spline), ("phi_dot", self._d1), ("phi_ddot", self._d2)):
            n_coef = len(s.t) - s.k - 1  # scipy pads derivative coefficients
            knots = [np.asarray(s.t, dtype=float).tolist()]
            coeffs = np.asarray(s.c[:n_coef], dtype=float).tolist()
            try:  # O(1) lookup on uniform knots, else binary search
                f = ca.Function.bspline(name, knots, coeffs, [int(s.k)], 1,
                                        {"lookup_mode": ["exact"]})
            except RuntimeError:
                f = ca.Function.bspline(name, knots, coeffs, [int(s.k)], 1,
                                        {"lookup_mode": ["binary"]})
            out.append(f)
        return tuple(out)

    def casadi_functions(self) -> tuple[ca.Function, ca.Function, ca.Function]:
        """casadi Functions ``t -> phi, phidot, phiddot`` (call them on MX; t is clamped by the caller)."""
        return self._casadi

    @functools.cached_property
    def _combined(self) -> BSpline:
        s, k = self.spline, self.spline.k
        # phi, phidot, phiddot all lie in the degree-k spline space whose interior
        # knots have their multiplicity raised by two; one B-spline with three
        # outputs then evaluates them with a single knot lookup.
        inner, mult = np.unique(s.t[k:len(s.t) - k], return_counts=True)
        inner, mult = inner[1:-1], mult[1:-1]
        knots = np.r_[np.full(k + 1, s.t[0]), np.repeat(inner, np.minimum(mult + 2, k)),
                      np.full(k + 1, s.t[-1])]
        n = knots.size - k - 1
        greville = np.clip(np.convolve(knots[1:-1], np.ones(k) / k, mode="valid")[:n],
                           knots[0], knots[-1])
        coef = np.column_stack([
            make_interp_spline(greville, f(greville), k=k, t=knots).c[:n]
            for f in (s, self._d1, self._d2)])
        return BSpline(knots, coef, k, extrapolate=False)

    @functools.cached_property
    def _casadi_tilt(self) -> ca.Function:
        b = self._combined
        return ca.Function.bspline("tilt", [b.t.tolist()], b.c.ravel().tolist(), [b.k], 3,
                                   {"lookup_mode": ["binary"]})

    @functools.cached_property
    def table(self) -> Optional["PolyTable"]:
        """The tilt as piecewise polynomials on uniform breakpoints (None if they are not
        uniform, e.g. an interpolated profile): see :class:`PolyTable`."""
        return PolyTable.from_spline(self.spline, self.t_start, self.t_end)

    def evaluate(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """phi (rad), phidot (rad/s) and phiddot (rad/s^2) at t (s) in one pass."""
        table = self.table
        if table is not None:
            return table.evaluate(t)
        out = self._combined(self._clamp(t))
        return out[..., 0], out[..., 1], out[..., 2]

    def casadi_tilt(self) -> ca.Function:
        """One casadi Function ``t -> [phi, phidot, phiddot]`` (rad, rad/s, rad/s^2); exact
        (the same piecewise polynomials as the scipy spline) and cheaper to evaluate than
        the three separate splines. The caller clamps t to [t_start, t_end]."""
        return self._casadi_tilt


@dataclass
class PolyTable:
    """phi, phidot, phiddot as polynomials on the uniform intervals of a spline.

    Interval ``i`` covers ``[t0 + i dk, t0 + (i + 1) dk]``; on it each of the three
    signals is ``sum_j coef[i, r, j] (t - t0 - i dk)^j`` (row r = 0, 1, 2: rad, rad/s,
    rad/s^2). With uniform breakpoints the interval is found by one division, not
    a search, in numpy (:meth:`evaluate`) and in compiled code alike (the
    integrators take ``coef`` flattened as a parameter). Times are clamped to
    ``[t_start, t_end]``.
    """

    t0: float
    dk: float
    coef: np.ndarray  # (n_intervals, 3, degree + 1)
    t_start: float
    t_end: float

    @classmethod
    def from_spline(cls, spline: BSpline, t_start: float, t_end: float,
                    rtol: float = 1e-9) -> Optional["PolyTable"]:
        """The table of a scipy B-spline over [``t_start``, ``t_end``] (s), or None if its
        breakpoints are not uniform (to ``rtol``, relative)."""
        k = spline.k
        br = np.unique(np.asarray(spline.t[k:len(spline.t) - k], dtype=float))
        if br.size < 2:
            return None
        steps = np.diff(br)
        dk = float((br[-1] - br[0]) / (br.size - 1))
        if np.max(np.abs(steps - dk)) > rtol * dk:
            return None
        n = br.size - 1
        rows = []
        for d in range(3):
            pp = PPoly.from_spline(spline.derivative(d) if d else spline)
            # pp.x holds every knot (zero-length end intervals included); take the
            # piece starting at each breakpoint, coefficients in descending powers
            idx = np.searchsorted(pp.x, br[:-1] + 0.5 * dk) - 1
            c = pp.c[:, idx].T[:, ::-1]  # (n, k + 1 - d), ascending powers
            rows.append(np.pad(c, ((0, 0), (0, d))))
        coef = np.ascontiguousarray(np.stack(rows, axis=1))
        return cls(float(br[0]), dk, coef, float(t_start), float(t_end))

    @property
    def n(self) -> int:
        """Number of intervals."""
        return int(self.coef.shape[0])

    def evaluate(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """phi (rad), phidot (rad/s), phiddot (rad/s^2) at t (s), clamped to the span."""
        t = np.asarray(t, dtype=float)
        u = (np.clip(t.ravel(), self.t_start, self.t_end) - self.t0) / self.dk
        i = np.clip(np.floor(u).astype(np.intp), 0, self.n - 1)
        s = ((u - i) * self.dk)[None, :]
        m = self.coef.shape[-1]
        c = np.take(self._by_power, i, axis=2)  # (m, 3, N)
        out = c[m - 1].copy()
        for j in range(m - 2, -1, -1):
            out *= s
            out += c[j]
        return tuple(row.reshape(t.shape) for row in out)

    @functools.cached_property
    def _by_power(self) -> np.ndarray:
        return np.ascontiguousarray(self.coef.transpose(2, 1, 0))

    def casadi(self, t: Any, table: Any, t0: Any, dk: Any, n: Any) -> list:
        """[phi, phidot, phiddot] of MX time ``t`` (clamped by the caller) with the
        flattened coefficients ``table`` and the breakpoint data (t0, dk, n) given as
        MX too, so one compiled function serves every tilt of this degree."""
        m = self.coef.shape[-1]
        u = (t - t0) / dk
        i = ca.fmin(ca.fmax(ca.floor(u), 0), n - 1)
        s = (u - i) * dk
        # the gathered coefficients are piecewise constant in t: no derivative flows
        # through them (no_grad keeps a zero seed of the whole table out of the
        # derivative code), while s carries d/dt exactly
        idx = i * (3 * m) + ca.DM(np.arange(3 * m))
        c = ca.no_grad(table[idx])
        out = []
        for r in range(3):
            acc = c[r * m + m - 1]
            for j in range(m - 2, -1, -1):
                acc = acc * s + c[r * m + j]
            out.append(acc)
        return out


class SmoothTilt(TiltSpline):
    """Quintic smoothing spline of sampled tilt (see the module docstring).

    Parameters
    ----------
    t : sample times (s), strictly increasing, at least 3.
    phi : tilt samples (rad), e.g. quantised hall counts converted by :func:`counts_to_phi`.
    cutoff_hz : -6 dB frequency f_c of the smoothing (Hz).
    """

    def __init__(self, t: Any, phi: Any, cutoff_hz: float = DEFAULT_CUTOFF_HZ):
        t = np.asarray(t, dtype=float).ravel()
        phi = np.asarray(phi, dtype=float).ravel()
        if t.shape != phi.shape:
            raise ValueError("t and phi must have the same length")
        if t.size < 3:
            raise ValueError("at least 3 tilt samples are needed")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(phi))):
            raise ValueError("tilt samples must be finite")
        if np.any(np.diff(t) <= 0):
            raise ValueError("tilt sample times must be strictly increasing")
        if not (math.isfinite(cutoff_hz) and cutoff_hz > 0):
            raise ValueError("cutoff_hz must be > 0")
        self.cutoff_hz = float(cutoff_hz)
        self.samples_t, self.samples_phi = t, phi
        tp, yp = _pad_ends(t, phi, 1.0 / self.cutoff_hz)
        super().__init__(_smoothing_spline(tp, yp, self.cutoff_hz), t[0], t[-1])


def _pad_ends(t: np.ndarray, y: np.ndarray, length: float) -> tuple[np.ndarray, np.ndarray]:
    """Extend samples by ``length`` (s) at both ends with a cubic least-squares fit to the
    first / last ``length`` seconds (same mean spacing)."""
    dt = (t[-1] - t[0]) / (t.size - 1)
    n = max(int(round(length / dt)), 1)
    ts, ys = [t], [y]
    for end, sign in ((0, -1.0), (-1, 1.0)):
        window = np.abs(t - t[end]) <= length
        if window.sum() < 2:
            window = np.zeros(t.size, dtype=bool)
            window[[0, 1] if end == 0 else [-2, -1]] = True
        deg = min(3, int(window.sum()) - 1)
        coef = np.polynomial.polynomial.polyfit(t[window] - t[end], y[window], deg)
        extra = t[end] + sign * dt * np.arange(1, n + 1)
        val = np.polynomial.polynomial.polyval(extra - t[end], coef)
        if end == 0:
            ts.insert(0, extra[::-1])
            ys.insert(0, val[::-1])
        else:
            ts.append(extra)
            ys.append(val)
    return np.concatenate(ts), np.concatenate(ys)


def _derivative_operator(knots: np.ndarray, k: int, n: int) -> sp.csr_matrix:
    """Sparse map from B-spline coefficients (degree k) to those of the derivative."""
    i = np.arange(n - 1)
    w = k / (knots[i + k + 1] - knots[i + 1])
    return sp.csr_matrix((np.r_[-w, w], (np.r_[i, i], np.r_[i, i + 1])), shape=(n - 1, n))


def _smoothing_spline(t: np.ndarray, y: np.ndarray, cutoff_hz: float) -> BSpline:
    k, m = DEGREE, PENALTY_ORDER
    span = t[-1] - t[0]
    n_int = int(np.clip(math.ceil(span * 5.0 * cutoff_hz), 1, 4 * t.size))
    inner = np.linspace(t[0], t[-1], n_int + 1)
    knots = np.r_[np.full(k, t[0]), inner, np.full(k, t[-1])]
    n = knots.size - k - 1
    B = BSpline.design_matrix(t, knots, k).tocsr()
    # D maps coefficients to those of s^(m), a degree k-m spline on knots[m:-m].
    D = sp.identity(n, format="csr")
    kk, tk, nn = k, knots, n
    for _ in range(m):
        D = _derivative_operator(tk, kk, nn) @ D
        tk, kk, nn = tk[1:-1], kk - 1, nn - 1
    # Gram matrix of the degree k-m basis by Gauss-Legendre quadrature (exact).
    xg, wg = np.polynomial.legendre.leggauss(kk + 1)
    a, b = inner[:-1], inner[1:]
    xq = (0.5 * (b - a)[:, None] * (xg[None, :] + 1) + a[:, None]).ravel()
    wq = (0.5 * (b - a)[:, None] * wg[None, :]).ravel()
    Bq = BSpline.design_matrix(np.clip(xq, t[0], t[-1]), tk, kk).tocsr()
    G = Bq.T @ sp.diags(wq) @ Bq
    lam = 1.0 / ((span / (t.size - 1)) * (2.0 * math.pi * cutoff_hz) ** (2 * m))
    # Fit about the mean so large constant tilts lose no precision.
    y0 = float(np.mean(y))
    A = (B.T @ B + lam * (D.T @ G @ D)).tocsc()
    c = spsolve(A, B.T @ (y - y0)) + y0
    return BSpline(knots, np.asarray(c, dtype=float), k, extrapolate=False)


@dataclass
class TiltLog:
    """A tilt record: times ``t`` (s), tilt ``phi`` (rad), where it came from.

    ``theta`` (rad, NaN where the ball was not found) is set when the log is a
    ``track`` artifact; ``path`` is the file it was read from.
    """

    t: np.ndarray
    phi: np.ndarray
    source: str
    theta: Optional[np.ndarray] = None
    path: Optional[str] = None

    @property
    def first_theta(self) -> Optional[float]:
        """The first found theta of a track artifact (rad), else None."""
        if self.theta is None:
            return None
        ok = np.flatnonzero(np.isfinite(self.theta))
        return float(self.theta[ok[0]]) if ok.size else None

    def smooth(self, cutoff_hz: float = DEFAULT_CUTOFF_HZ) -> SmoothTilt:
        """The tilt smoothed with cutoff ``cutoff_hz`` (Hz; see :class:`SmoothTilt`)."""
        return SmoothTilt(self.t, self.phi, cutoff_hz)


def _check_samples(path: Path, t: np.ndarray, phi: np.ndarray, phi_field: str,
                   t_field: str = "t") -> None:
    if t.size < 3:
        raise InputError(f"only {t.size} samples; at least 3 are needed", file=path, field=t_field)
    for name, arr in ((t_field, t), (phi_field, phi)):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise InputError(f"value is NaN or infinite at sample {bad[0]}", file=path, field=name)
    step = np.flatnonzero(np.diff(t) <= 0)
    if step.size:
        i = int(step[0]) + 1
        raise InputError(f"time is not strictly increasing at sample {i} "
                         f"(t = {t[i - 1]:.9g} then {t[i]:.9g} s)", file=path, field=t_field)


def _read_csv(path: Path, cfg: Any) -> TiltLog:
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read tilt log ({exc.__class__.__name__})", file=path) from None
    except csv.Error as exc:
        raise InputError(f"malformed CSV: {exc}", file=path) from None
    if not rows:
        raise InputError("tilt log is empty (expected a header with t and counts or phi)",
                         file=path)
    header = [h.strip() for h in rows[0]]
    if "t" not in header:
        raise InputError(f"column is missing (header has {', '.join(header) or 'nothing'})",
                         file=path, field="t")
    if "counts" in header:
        col = "counts"
    elif "phi" in header:
        col = "phi"
    else:
        raise InputError(f"column is missing: need 'counts' (hall counts) or 'phi' (rad); "
                         f"header has {', '.join(header)}", file=path, field="counts|phi")
    it, ic = header.index("t"), header.index(col)
    values = np.empty((len(rows) - 1, 2))
    for j, row in enumerate(rows[1:]):
        for k, (idx, name) in enumerate(((it, "t"), (ic, col))):
            try:
                values[j, k] = float(row[idx])
            except (IndexError, ValueError):
                cell = row[idx] if idx < len(row) else ""
                raise InputError(f"not a number: {cell!r} in data row {j + 1}",
                                 file=path, field=name) from None
    t, raw = values[:, 0], values[:, 1]
    _check_samples(path, t, raw, col)
    phi = counts_to_phi(raw, cfg.hall) if col == "counts" else raw
    return TiltLog(t=t, phi=phi, source=f"{path} ({col})", path=str(path))


def _read_track(path: Path) -> TiltLog:
    from coretray_cli.io.artifacts import read_artifact

    art = read_artifact(path, "track", required=["time", "phi"])
    t = np.asarray(art["time"], dtype=float).ravel()
    phi = np.asarray(art["phi"], dtype=float).ravel()
    if t.shape != phi.shape:
        raise InputError(f"phi has {phi.size} samples but time has {t.size}", file=path,
                         field="phi")
    _check_samples(path, t, phi, "phi", t_field="time")
    theta = np.asarray(art["theta"], dtype=float).ravel() if "theta" in art else None
    if theta is not None:
        theta = np.where(art.found_mask(theta.size), theta, np.nan)
    return TiltLog(t=t, phi=phi, source=f"{path} (track)", theta=theta, path=str(path))


def read_tilt_log(path: str | Path, cfg: Any) -> TiltLog:
    """Read the tilt log at ``path``: a CSV with ``t`` (s) and ``counts`` (hall) or ``phi``
    (rad), or a ``track`` artifact (its ``time`` and ``phi``).

    ``cfg`` is the tray config (its ``hall`` section converts counts). If a CSV has
    both ``counts`` and ``phi``, the raw ``counts`` are used. Lines starting with
    ``#`` are comments. A missing file or column, a non-number, NaN, time that
    is not strictly increasing or fewer than 3 samples raise InputError.
    """
    path = Path(path)
    if not path.exists():
        raise InputError("file not found", file=path)
    if not path.is_file():
        raise InputError("not a file", file=path)
    try:
        is_h5 = h5py.is_hdf5(path)
    except OSError:
        is_h5 = False
    return _read_track(path) if is_h5 else _read_csv(path, cfg)
