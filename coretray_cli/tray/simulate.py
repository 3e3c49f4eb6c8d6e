"""Simulating the ball in the tilting tray: integration and end-stop events.

:func:`simulate_tray` integrates the theta equation of
:mod:`coretray_cli.tray.dynamics` with the tilt phi(t) prescribed. The
right-hand side, including the smoothed tilt spline, is a casadi expression
graph evaluated in compiled code; no Python runs between integrator steps.

Methods (``method=``):

* ``"auto"`` (default): casadi's adaptive explicit Dormand-Prince 5(4) pair
  ``erk`` with the tray-end events located inside the integrator
  (:mod:`coretray_cli.tray.native`): one call per simulation. Should it fail
  (a stiff design exhausting its step budget), the run is repeated with
  ``"rosenbrock"``.
* ``"rosenbrock"``: casadi's L-stable, stiffly accurate Rosenbrock-Wanner 5(4)
  method, same in-integrator events: the stiff-capable choice.
* ``"bdf"`` / ``"adams"``: SUNDIALS CVODES (variable-order BDF with Newton
  iterations, or Adams), integrating chunks of output samples. After each
  chunk the samples are checked for a crossing of a tray end (also between
  samples, by the cubic Hermite interpolant); the crossing is located on the
  quintic Hermite interpolant (theta, thetadot, thetaddot at both samples) and
  polished by a Newton step on the integrated theta. Chunks end shortly after
  the predicted arrival at an end, so little work is thrown away.

All methods agree to the integration tolerance (tested). At an end,
``thetadot`` is reversed and scaled by the coefficient of restitution ``e``.
When the rebound speed falls below ``rest_speed`` while the ball is pushed
into the end, the ball rests there (theta at the limit, thetadot = 0) until
its free acceleration points away again ("leave"), so a decaying bounce
sequence cannot stall the run. Every bounce, rest and leave is recorded as an
event (time, theta, kind, end, thetadot before and after).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from typing import Any, Optional

import casadi as ca
import numpy as np
from scipy.optimize import brentq

from coretray_cli.errors import InputError, NoSolutionError
from coretray_cli.tray.dynamics import TrayDynamics, tray_dynamics
from coretray_cli.tray.native import NX, native_integrators, run_native
from coretray_cli.tray.tilt import TiltInput, TiltSpline

#: Integration methods: in-integrator events with casadi's explicit Dormand-Prince
#: pair, falling back to its L-stable Rosenbrock method ("auto"), either of them
#: alone, or SUNDIALS CVODES (BDF or Adams) with events located between calls.
METHODS = ("auto", "erk", "rosenbrock", "bdf", "adams")
#: Default integrator tolerances (relative, absolute in rad and rad/s).
DEFAULT_RTOL = 1e-9
DEFAULT_ATOL = 1e-10


@dataclass
class TrayEvent:
    """A tray-end event: ``kind`` is "bounce", "rest" or "leave"; ``end`` is "lower"/"upper"."""

    time: float
    theta: float
    kind: str
    end: str
    theta_dot_before: float
    theta_dot_after: float


@dataclass
class TraySimResult:
    """A simulated ball trajectory (SI units; angles in rad) and its events."""

    time: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    theta_ddot: Optional[np.ndarray]
    phi: np.ndarray
    phi_dot: np.ndarray
    phi_ddot: np.ndarray
    tilt_torque: Optional[np.ndarray]
    ball_position: Optional[np.ndarray]
    events: list[TrayEvent] = field(default_factory=list)
    c: float = 0.0
    stats: dict = field(default_factory=dict)

    def event_arrays(self) -> dict[str, np.ndarray]:
        """Events as arrays: time (s), theta (rad), kind, end, theta_dot_before/after (rad/s)."""
        ev = self.events
        return {"time": np.array([e.time for e in ev], dtype=float),
                "theta": np.array([e.theta for e in ev], dtype=float),
                "kind": np.array([e.kind for e in ev], dtype=object),
                "end": np.array([e.end for e in ev], dtype=object),
                "theta_dot_before": np.array([e.theta_dot_before for e in ev], dtype=float),
                "theta_dot_after": np.array([e.theta_dot_after for e in ev], dtype=float)}


class _Integrators:
    """CVODES integrators and helper functions for one (dynamics, tilt, options) triple.

    The ODE is written in a warped time ``tau``: ``t = t_a + delta min(tau, 1) +
    h max(tau - 1, 0)`` with parameters ``p = [c, t_a, delta, h]``. The outputs at
    ``tau = 1, 2, ..., K`` are then the times ``t_a + delta``, ``+ h``, ``+ 2 h``, ...:
    one integrator per chunk length K serves every chunk of a uniformly sampled
    output grid, whether it starts on a sample or at an event between samples.
    """

    def __init__(self, dyn: TrayDynamics, spline: TiltSpline, opts: dict):
        self.dyn, self.spline, self.opts = dyn, spline, opts
        x, p, tau = ca.MX.sym("x", 2), ca.MX.sym("p", 4), ca.MX.sym("tau")
        t = p[1] + p[2] * ca.fmin(tau, 1) + p[3] * ca.fmax(tau - 1, 0)
        dt_dtau = ca.if_else(tau <= 1, p[2], p[3])
        acc = self._acc_expr(t, x[0], x[1], p[0])
        self.dae = {"x": x, "p": p, "t": tau, "ode": dt_dtau * ca.vertcat(x[1], acc)}
        ts, th, thd, c = (ca.MX.sym(n) for n in ("t", "theta", "thetadot", "c"))
        self.acc = ca.Function("acc", [ts, th, thd, c], [self._acc_expr(ts, th, thd, c)])
        self.acc2 = self.acc.map(2)
        self._chunks: dict[int, ca.Function] = {}
        self._maps: dict[int, ca.Function] = {}

    def _acc_expr(self, t: Any, theta: Any, thetadot: Any, c: Any) -> Any:
        s = self.spline
        tc = ca.fmin(ca.fmax(t, s.t_start), s.t_end)
        tilt = s.casadi_tilt()(tc)
        return self.dyn.theta_ddot(theta, thetadot, tilt[0], tilt[1], tilt[2], c)

    def chunk(self, k: int) -> ca.Function:
        """Integrator with outputs at tau = 1 .. k."""
        f = self._chunks.get(k)
        if f is None:
            if len(self._chunks) > 24:
                self._chunks.clear()
            opts = dict(self.opts)
            plugin = opts.pop("plugin", "cvodes")
            if plugin == "rosenbrock":
                opts["control_group_size"] = [k]
            f = ca.integrator("tray", plugin, self.dae, 0.0,
                              [float(i) for i in range(1, k + 1)], opts)
            self._chunks[k] = f
        return f

    def acc_many(self, t: np.ndarray, theta: Any, thetadot: Any, c: float) -> np.ndarray:
        """Free thetaddot (rad/s^2) at times t (vectorised over t)."""
        n = t.size
        f = self._maps.get(n)
        if f is None:
            if len(self._maps) > 8:
                self._maps.clear()
            f = self._maps[n] = self.acc.map(n)
        th = np.broadcast_to(np.asarray(theta, dtype=float), (n,))
        thd = np.broadcast_to(np.asarray(thetadot, dtype=float), (n,))
        return np.asarray(f(t[None, :], th[None, :], thd[None, :], c)).ravel()


_LOCK = threading.Lock()


def _integrators(dyn: TrayDynamics, spline: TiltSpline, opts: dict) -> _Integrators:
    """Integrators cached on the spline itself (they live as long as the tilt does)."""
    key = (id(dyn), tuple(sorted(opts.items())))
    with _LOCK:
        per_spline = spline.__dict__.setdefault("_integrators", {})
        integ = per_spline.get(key)
        if integ is None or integ.dyn is not dyn:
            if len(per_spline) > 8:
                per_spline.clear()
            integ = per_spline[key] = _Integrators(dyn, spline, opts)
    return integ


def _as_spline(tilt: Any, t0: float, t1: float) -> TiltSpline:
    if isinstance(tilt, TiltSpline):
        return tilt
    for name in ("phi", "phi_dot", "phi_ddot"):
        if not callable(getattr(tilt, name, None)):
            raise TypeError(f"tilt input needs a vectorised .{name}(t) method")
    return TiltSpline.from_profile(tilt, t0, t1)


class _Runner:
    """State machine of one simulation: free flight, bounces, resting at an end."""

    def __init__(self, integ: _Integrators, t_eval: np.ndarray, c: float, limits: tuple,
                 e: float, rest_speed: float, event_tol: float, chunk: int, max_events: int):
        self.integ, self.t, self.c = integ, t_eval, c
        self.lo, self.hi = limits
        self.e, self.rest_speed, self.event_tol = e, rest_speed, event_tol
        self.chunk, self.max_events = chunk, max_events
        n = t_eval.size
        self.theta, self.theta_dot = np.empty(n), np.empty(n)
        self.resting = np.zeros(n, dtype=bool)
        self.events: list[TrayEvent] = []
        self.n_calls = 0
        # uniform[j]: t[j+1] - t[j] equals t[j] - t[j-1] (so a chunk may run on past j)
        dt = np.diff(t_eval)
        self.uniform = np.zeros(n, dtype=bool)
        if n > 2:
            self.uniform[1:-1] = np.abs(dt[1:] - dt[:-1]) <= 1e-9 * dt[:-1]

    # -- integration -----------------------------------------------------------
    def _integrate(self, x0: np.ndarray, ta: float, j: int, k: int) -> np.ndarray:
        """States at t[j .. j+k-1] from x0 at ta (< t[j]); the t[j..] must be uniform."""
        t = self.t
        h = float(t[j + 1] - t[j]) if k > 1 else 1.0
        self.n_calls += 1
        try:
            r = self.integ.chunk(k)(x0=x0, p=[self.c, ta, float(t[j] - ta), h])
        except RuntimeError as exc:
            raise NoSolutionError(f"integrator failed after t = {ta:.6g} s: {exc}") from None
        return np.asarray(r["xf"]).T

    def _step(self, x0: np.ndarray, ta: float, dt: float) -> np.ndarray:
        """State at ta + dt from x0 at ta."""
        self.n_calls += 1
        try:
            r = self.integ.chunk(1)(x0=x0, p=[self.c, ta, dt, 1.0])
        except RuntimeError as exc:
            raise NoSolutionError(f"integrator failed after t = {ta:.6g} s: {exc}") from None
        return np.asarray(r["xf"]).ravel()

    def _chunk_length(self, j: int, x: np.ndarray, t_cur: float, acc: float) -> int:
        """Samples to integrate next: up to ``chunk``, along the uniform run of t, and
        ending shortly after the time the ball is predicted to reach an end."""
        n = self.t.size
        k_max = min(self.chunk, n - j)
        if k_max <= 1:
            return max(k_max, 1)
        run = np.flatnonzero(~self.uniform[j + 1:j + k_max])
        k = int(run[0]) + 2 if run.size else k_max
        k = min(k, k_max)
        th, v = float(x[0]), float(x[1])
        limit = self.hi if v > 0 else self.lo
        d = limit - th
        # time to reach the end with constant acceleration: d = v s + a s^2 / 2
        disc = v * v + 2.0 * acc * d
        if v != 0 and disc >= 0:
            roots = [(-v + sq) / acc for sq in (math.sqrt(disc), -math.sqrt(disc))] \
                if acc != 0 else [d / v]
            s = min((r for r in roots if r > 0), default=math.inf)
            if math.isfinite(s):
                h = float(self.t[min(j + 1, n - 1)] - self.t[j]) or 1.0
                k_pred = int((t_cur + 1.2 * s + 0.02 - self.t[j]) / h) + 2
                k = min(k, max(k_pred, 4))
        return max(k, 1)

    # -- events -----------------------------------------------------------------
    def _outside(self, theta: float) -> int:
        return -1 if theta < self.lo - 1e-12 else (1 if theta > self.hi + 1e-12 else 0)

    def _first_crossing(self, ta: float, xa: np.ndarray, ts: np.ndarray,
                        xs: np.ndarray) -> Optional[tuple[int, int]]:
        """First interval k (from ts[k-1], or ta, to ts[k]) where theta leaves the tray,
        with the side (-1 lower, +1 upper). Samples beyond an end count, and so do
        intervals whose cubic Hermite interpolant pokes out (confirmed by the quintic
        at location)."""
        th, thd = xs[:, 0], xs[:, 1]
        lo, hi = self.lo - 1e-12, self.hi + 1e-12
        beyond = (th > hi) | (th < lo)
        first = int(np.argmax(beyond)) if beyond.any() else th.size
        # intervals before `first` whose end points come within h |thetadot| of an end
        tp = np.r_[ta, ts[:first]]
        thp = np.r_[xa[0], th[:first]]
        vp = np.abs(np.r_[xa[1], thd[:first]])
        if first:
            reach = np.diff(tp) * np.maximum(vp[:-1], vp[1:])
            near = np.flatnonzero((np.maximum(thp[:-1], thp[1:]) + reach > self.hi)
                                  | (np.minimum(thp[:-1], thp[1:]) - reach < self.lo))
            for k in near:
                h = tp[k + 1] - tp[k]
                d0 = h * (xa[1] if k == 0 else thd[k - 1])
                y0, y1, d1 = thp[k], thp[k + 1], h * thd[k]
                herm = _H00 * y0 + _H10 * d0 + _H01 * y1 + _H11 * d1
                if herm.max() > hi:
                    return int(k), 1
                if herm.min() < lo:
                    return int(k), -1
        if first < th.size:
            return first, (1 if th[first] > hi else -1)
        return None

    def _locate(self, ta: float, xa: np.ndarray, tb: float, xb: np.ndarray,
                side: int) -> Optional[tuple[float, np.ndarray, str]]:
        """Time and state where theta reaches the end ``side`` between ta and tb.

        First guess from the quintic Hermite interpolant (theta, thetadot and
        thetaddot at both ends), then Newton on the integrated theta (usually one
        single-interval integration). None if the quintic does not cross (a
        false alarm of the cubic check).
        """
        limit = self.lo if side < 0 else self.hi
        acc = np.asarray(self.integ.acc2(np.array([[ta, tb]]),
                                         np.array([[float(xa[0]), float(xb[0])]]),
                                         np.array([[float(xa[1]), float(xb[1])]]),
                                         self.c)).ravel()
        poly = _quintic_hermite(tb - ta, xa, acc[0], xb, acc[1])
        u = _first_root(poly, limit, side)
        if u is None:
            if not self._outside(xb[0]):
                return None
            u = 1.0
        h = tb - ta
        t_ev = ta + u * h
        for _ in range(8):
            x = self._step(xa, ta, t_ev - ta) if t_ev > ta else xa.copy()
            r = x[0] - limit
            if x[1] == 0 or abs(r) <= 1e-12:
                break
            dt = r / x[1]
            if abs(dt) <= 1e-6:
                # one Newton step in closed form: the remainder is thetaddot dt^2 / 2
                u_ev = min(max((t_ev - dt - ta) / h, 0.0), 1.0)
                acc_ev = float(np.polyval(np.polyder(poly[::-1], 2), u_ev)) / (h * h)
                t_ev -= dt
                x = np.array([limit, x[1] - dt * acc_ev])
                break
            t_ev = min(max(t_ev - dt, ta), tb)
        return t_ev, np.array([limit, x[1]]), ("lower" if side < 0 else "upper")

    def _record(self, ev: TrayEvent) -> None:
        self.events.append(ev)
        if len(self.events) > self.max_events:
            raise NoSolutionError(f"more than {self.max_events} tray-end events by "
                                  f"t = {ev.time:.6g} s (raise max_events or rest_speed)")

    def _free_acc(self, t: Any, theta: float, thetadot: float) -> np.ndarray:
        return self.integ.acc_many(np.atleast_1d(np.asarray(t, dtype=float)), theta, thetadot,
                                   self.c)

    def _bounce(self, t_ev: float, x_ev: np.ndarray, end: str) -> tuple[np.ndarray, bool]:
        """Apply restitution; return the new state and whether the ball now rests."""
        v_in = float(x_ev[1])
        v_out = -self.e * v_in
        into = -1.0 if end == "lower" else 1.0  # direction pointing into the end stop
        self._record(TrayEvent(t_ev, float(x_ev[0]), "bounce", end, v_in, v_out))
        if abs(v_out) < self.rest_speed:
            acc = float(self._free_acc(t_ev, x_ev[0], 0.0)[0])
            if acc * into >= 0:
                self._record(TrayEvent(t_ev, float(x_ev[0]), "rest", end, v_out, 0.0))
                return np.array([x_ev[0], 0.0]), True
        return np.array([x_ev[0], v_out]), False

    # -- main loop ----------------------------------------------------------------
    def run(self, theta0: float, thetadot0: float) -> None:
        t, n = self.t, self.t.size
        x = np.array([theta0, thetadot0], dtype=float)
        resting, end = False, ""
        at_end = ("lower" if abs(theta0 - self.lo) <= 1e-12 else
                  "upper" if abs(theta0 - self.hi) <= 1e-12 else "")
        if at_end:
            into = -1.0 if at_end == "lower" else 1.0
            if thetadot0 * into > 0:
                x, resting = self._bounce(float(t[0]), x, at_end)
            elif thetadot0 == 0 and self._free_acc(t[0], theta0, 0.0)[0] * into >= 0:
                self._record(TrayEvent(float(t[0]), theta0, "rest", at_end, 0.0, 0.0))
                resting = True
            end = at_end
        self.theta[0], self.theta_dot[0], self.resting[0] = x[0], x[1], resting
        t_cur, j = float(t[0]), 1  # x holds at t_cur; t[j] is the next output time
        acc = 0.0
        while j < n:
            if resting:
                t_cur, x, j, resting = self._advance_rest(t_cur, x, j, end)
                continue
            k = self._chunk_length(j, x, t_cur, acc)
            xs = self._integrate(x, t_cur, j, k)
            hit = self._first_crossing(t_cur, x, t[j:j + k], xs)
            if hit is not None:
                i, side = hit
                ta, xa = (t_cur, x) if i == 0 else (float(t[j + i - 1]), xs[i - 1].copy())
                found = self._locate(ta, xa, float(t[j + i]), xs[i], side)
                if found is None:  # the cubic check's false alarm: keep the samples
                    hit = None
            if hit is None:
                self.theta[j:j + k], self.theta_dot[j:j + k] = xs[:, 0], xs[:, 1]
                if k >= 2:
                    acc = float((xs[-1, 1] - xs[-2, 1]) / (t[j + k - 1] - t[j + k - 2]))
                t_cur, x, j = float(t[j + k - 1]), xs[-1].copy(), j + k
                continue
            self.theta[j:j + i], self.theta_dot[j:j + i] = xs[:i, 0], xs[:i, 1]
            t_ev, x_ev, end = found
            x, resting = self._bounce(t_ev, x_ev, end)
            acc = 0.0
            t_cur, j = t_ev, j + i
            while j < n and t[j] <= t_cur:  # event exactly on a sample
                self.theta[j], self.theta_dot[j], self.resting[j] = x[0], x[1], resting
                j += 1

    def _advance_rest(self, t_cur: float, x: np.ndarray, j: int, end: str):
        """Hold the ball at the end until its free acceleration points away."""
        n = self.t.size
        j1 = min(j + self.chunk, n)
        ts = self.t[j:j1]
        away = 1.0 if end == "lower" else -1.0
        acc = self._free_acc(ts, x[0], 0.0)
        leave = np.flatnonzero(acc * away > 0)
        if leave.size == 0:
            self.theta[j:j1], self.theta_dot[j:j1], self.resting[j:j1] = x[0], 0.0, True
            return float(ts[-1]), x, j1, True
        k = int(leave[0])
        self.theta[j:j + k], self.theta_dot[j:j + k], self.resting[j:j + k] = x[0], 0.0, True
        ta = t_cur if k == 0 else float(ts[k - 1])
        tb = float(ts[k])
        fa = float(self._free_acc(ta, x[0], 0.0)[0]) * away
        if fa > 0:
            t_leave = ta
        else:
            t_leave = brentq(lambda s: float(self._free_acc(s, x[0], 0.0)[0]) * away, ta, tb,
                             xtol=self.event_tol)
        self._record(TrayEvent(t_leave, float(x[0]), "leave", end, 0.0, 0.0))
        return t_leave, np.array([x[0], 0.0]), j + k, False


def _quintic_hermite(h: float, x0: np.ndarray, a0: float, x1: np.ndarray,
                     a1: float) -> np.ndarray:
    """Coefficients (ascending powers of u in [0, 1]) of the quintic matching theta,
    thetadot and thetaddot at both ends of an interval of length h."""
    y0, d0, s0 = x0[0], x0[1] * h, a0 * h * h
    y1, d1, s1 = x1[0], x1[1] * h, a1 * h * h
    c3 = 10 * (y1 - y0) - 6 * d0 - 4 * d1 - 1.5 * s0 + 0.5 * s1
    c4 = -15 * (y1 - y0) + 8 * d0 + 7 * d1 + 1.5 * s0 - s1
    c5 = 6 * (y1 - y0) - 3 * (d0 + d1) - 0.5 * s0 + 0.5 * s1
    return np.array([y0, d0, 0.5 * s0, c3, c4, c5], dtype=float)


_U = np.linspace(0.0, 1.0, 65)
_UH = np.linspace(0.1, 0.9, 9)
_H00, _H10 = 2 * _UH ** 3 - 3 * _UH ** 2 + 1, _UH ** 3 - 2 * _UH ** 2 + _UH
_H01, _H11 = -2 * _UH ** 3 + 3 * _UH ** 2, _UH ** 3 - _UH ** 2
_POW = _U[:, None] ** np.arange(6)[None, :]


def _first_root(poly: np.ndarray, limit: float, side: int) -> Optional[float]:
    """Smallest u in (0, 1] where the quintic crosses ``limit`` outwards (side -1: downwards).

    Sign changes are bracketed on a 64-interval grid and polished by bisection
    to 1e-15 in u.
    """
    g = side * (_POW @ poly - limit)  # > 0 beyond the end
    idx = np.flatnonzero((g[:-1] <= 0) & (g[1:] > 0))
    if idx.size == 0:
        return None
    a, b = float(_U[idx[0]]), float(_U[idx[0] + 1])
    c0, c1, c2, c3, c4, c5 = (float(v) for v in poly)
    c0 -= limit
    for _ in range(60):
        m = 0.5 * (a + b)
        if side * (((((c5 * m + c4) * m + c3) * m + c2) * m + c1) * m + c0) > 0:
            b = m
        else:
            a = m
        if b - a < 1e-15:
            break
    return b


def simulate_tray(cfg: Any, tilt: TiltInput, t_eval: Any, theta0: float,
                  thetadot0: float = 0.0, c: Optional[float] = None, *,
                  rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL,
                  method: str = "auto", chunk_s: float = 5.0, rest_speed: float = 1e-3,
                  event_tol: float = 1e-10, max_events: int = 10000,
                  derived: bool = True,
                  dynamics: Optional[TrayDynamics] = None) -> TraySimResult:
    """Simulate the ball on the tray driven by a prescribed tilt.

    Parameters
    ----------
    cfg : tray config (:class:`~coretray_cli.config.tray.TrayConfig`).
    tilt : the tilt phi(t): a :class:`~coretray_cli.tray.tilt.SmoothTilt` /
        ``TiltSpline``, or anything with vectorised ``phi``, ``phi_dot``,
        ``phi_ddot`` methods (then interpolated by a quintic spline every 1 ms).
    t_eval : output times (s), strictly increasing, inside the tilt's time span;
        the simulation starts at ``t_eval[0]``.
    theta0, thetadot0 : initial ball angle (rad) and rate (rad/s); theta0 must lie
        within the tray's theta limits.
    c : rolling resistance (N m s/rad); default the config's ``damping.c``.
    rtol, atol : integrator relative and absolute tolerances (rad, rad/s).
    method : "auto" (default), "erk", "rosenbrock" (stiff-capable), or CVODES
        "bdf" (stiff-capable) / "adams"; see the module docstring.
    chunk_s : longest span integrated per call by the CVODES methods (s).
    rest_speed : rebound speed (rad/s) below which a ball pushed into an end rests.
    event_tol : tolerance of the event times (s).
    max_events : stop with NoSolutionError after this many events.
    derived : also compute thetaddot, the tilt torque and the ball position (set
        False when only theta is needed, e.g. inside a fit; those fields are then None).
    dynamics : precompiled dynamics (default: the cached one of ``cfg``).
    """
    t_eval = np.asarray(t_eval, dtype=float).ravel()
    if t_eval.size < 1 or not np.all(np.isfinite(t_eval)):
        raise InputError("output times must be finite and not empty", field="t_eval")
    if np.any(np.diff(t_eval) <= 0):
        raise InputError("output times must be strictly increasing", field="t_eval")
    lo, hi = cfg.tray.theta_limits
    if not (math.isfinite(theta0) and lo - 1e-12 <= theta0 <= hi + 1e-12):
        raise InputError(f"theta0 = {math.degrees(theta0):.6g} deg is outside the tray's "
                         f"theta limits {list(cfg.tray.theta_limits_deg)} deg", field="theta0")
    if not math.isfinite(thetadot0):
        raise InputError("thetadot0 must be finite", field="thetadot0")
    theta0 = min(max(theta0, lo), hi)
    c = float(cfg.damping.c if c is None else c)
    if not (math.isfinite(c) and c >= 0):
        raise InputError(f"c = {c} must be >= 0 N m s/rad", field="c")
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}")

    spline = _as_spline(tilt, float(t_eval[0]), float(t_eval[-1]))
    slack = 1e-9 * max(1.0, abs(spline.t_end))
    if t_eval[0] < spline.t_start - slack or t_eval[-1] > spline.t_end + slack:
        raise InputError(f"output times [{t_eval[0]:.6g}, {t_eval[-1]:.6g}] s reach outside "
                         f"the tilt log [{spline.t_start:.6g}, {spline.t_end:.6g}] s",
                         field="t_eval")
    dyn = dynamics if dynamics is not None else tray_dynamics(cfg)
    e = float(cfg.tray.restitution)
    if method in ("bdf", "adams"):
        opts = {"abstol": float(atol), "reltol": float(rtol), "max_num_steps": 200000,
                "linear_multistep_method": method,
                "nonlinear_solver_iteration": "newton" if method == "bdf" else "functional"}
        integ = _integrators(dyn, spline, opts)
        dt = float(np.median(np.diff(t_eval))) if t_eval.size > 1 else 1.0
        chunk = max(1, int(round(chunk_s / dt)))
        runner = _Runner(integ, t_eval, c, (lo, hi), e, rest_speed, event_tol, chunk,
                         max_events)
        runner.run(float(theta0), float(thetadot0))
        theta, theta_dot, resting = runner.theta, runner.theta_dot, runner.resting
        events, n_calls, used, lost = runner.events, runner.n_calls, method, 0
    else:
        plugins = {"auto": ("erk", "rosenbrock"), "erk": ("erk",),
                   "rosenbrock": ("rosenbrock",)}[method]
        for i, plugin in enumerate(plugins):
            nat = native_integrators(dyn, spline, (lo, hi), e, rest_speed, plugin,
                                     float(rtol), float(atol), max_events)
            try:
                theta, theta_dot, resting, events, lost = _run_native(
                    nat, t_eval, float(theta0), float(thetadot0), c, lo, hi, e, rest_speed)
                break
            except NoSolutionError:
                if i == len(plugins) - 1:
                    raise
        n_calls, used = nat.n_calls, plugin

    phi, phid, phidd = (np.ascontiguousarray(a) for a in spline.evaluate(t_eval))
    thdd = tau = pos = None
    if derived:
        thdd, tau = dyn.accel_and_torque_num(theta, theta_dot, phi, phid, phidd, c, resting)
        pos = dyn.geometry.ball_center_world(theta, phi)
    return TraySimResult(time=t_eval, theta=theta, theta_dot=theta_dot, theta_ddot=thdd,
                         phi=phi, phi_dot=phid, phi_ddot=phidd, tilt_torque=tau,
                         ball_position=pos, events=events, c=c,
                         stats={"integrator_calls": n_calls, "method": used,
                                "rtol": rtol, "atol": atol, "events_unresolved": lost})


def _run_native(nat: Any, t_eval: np.ndarray, theta0: float, thetadot0: float, c: float,
                lo: float, hi: float, e: float, rest_speed: float):
    """theta, thetadot, resting mask, events and the count of events that could not be
    resolved (more than one in an output interval even after refinement)."""
    events: list[TrayEvent] = []
    x0 = np.zeros(NX)
    x0[0], x0[1] = theta0, thetadot0
    end = "lower" if abs(theta0 - lo) <= 1e-12 else "upper" if abs(theta0 - hi) <= 1e-12 else ""
    if end:
        side = -1.0 if end == "lower" else 1.0
        x0[0] = lo if side < 0 else hi
        pushed = nat.free_acc(float(t_eval[0]), x0[0], c) * side >= 0
        if thetadot0 * side > 0:
            v_out = -e * thetadot0
            events.append(TrayEvent(float(t_eval[0]), x0[0], "bounce", end, thetadot0, v_out))
            x0[1] = v_out
            if abs(v_out) < rest_speed and pushed:
                events.append(TrayEvent(float(t_eval[0]), x0[0], "rest", end, v_out, 0.0))
                x0[1], x0[2] = 0.0, side
        elif thetadot0 == 0 and pushed:
            events.append(TrayEvent(float(t_eval[0]), x0[0], "rest", end, 0.0, 0.0))
            x0[2] = side
    X, found, lost = run_native(nat, t_eval, x0, c, lo, hi, e)
    for t_ev, kind, which, vb, va in found:
        events.append(TrayEvent(t_ev, lo if which == "lower" else hi, kind, which, vb, va))
    resting = X[2] != 0
    return X[0].copy(), X[1].copy(), resting, events, lost
