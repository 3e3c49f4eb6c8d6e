"""Methods ``bdf`` and ``adams``: SUNDIALS CVODES, events located between integrator calls.

CVODES (variable-order BDF with Newton iterations, or Adams with functional
iterations) integrates chunks of output samples in the warped time of
:mod:`coretray_cli.tray.rhs`. After each chunk the samples are checked for a
crossing of a tray end (also between samples, by the cubic Hermite
interpolant); the crossing is located on the quintic Hermite interpolant
(theta, thetadot, thetaddot at both samples) and polished by Newton steps on
the integrated theta until the last step's own error is below ``event_tol``.
Chunks end shortly after the predicted arrival at an end, so little work is
thrown away. At the end the rule of :mod:`coretray_cli.tray.endstop` applies; a
resting ball leaves at the root (to ``event_tol``) of its free acceleration.
"""

from __future__ import annotations

import math
from typing import Any, Optional

import casadi as ca
import numpy as np
from scipy.optimize import brentq

from coretray_cli.cache import BoundedCache
from coretray_cli.errors import NoSolutionError
from coretray_cli.tray.endstop import SLACK, EndStops, TrayEvent, pushes
from coretray_cli.tray.engine import UNIFORM_RTOL, Engine, EngineResult, cached_on_spline
from coretray_cli.tray.rhs import FreeAcceleration, warp_rate, warped_time

#: CVODES steps allowed per call.
MAX_NUM_STEPS = 200000
#: A chunk ends this long (s) after the predicted arrival at an end, and the prediction
#: (constant acceleration) is stretched by this factor (1): a late arrival costs a chunk.
ARRIVAL_MARGIN_S, ARRIVAL_STRETCH = 0.02, 1.2
#: Fewest samples of a chunk cut short by a predicted arrival.
MIN_CHUNK = 4
#: Newton steps at most when locating an end on the integrated theta.
MAX_NEWTON = 8


class _Cvodes:
    """CVODES integrators and the free acceleration for one (dynamics, tilt, options)."""

    def __init__(self, dyn: Any, spline: Any, opts: dict):
        self.dyn, self.spline, self.opts = dyn, spline, opts
        rhs = FreeAcceleration(dyn, spline)
        x, p, tau = ca.MX.sym("x", 2), ca.MX.sym("p", 4), ca.MX.sym("tau")
        t = warped_time(tau, p)
        acc = rhs(t, x[0], x[1], p[0])
        self.dae = {"x": x, "p": p, "t": tau, "ode": warp_rate(tau, p) * ca.vertcat(x[1], acc)}
        self.acc = rhs.function()
        self.acc2 = self.acc.map(2)
        self._chunks = BoundedCache(24)
        self._maps = BoundedCache(8)

    def chunk(self, k: int) -> ca.Function:
        """Integrator with outputs at tau = 1 .. k."""
        return self._chunks.get_or_make(k, lambda: ca.integrator(
            "tray", "cvodes", self.dae, 0.0, [float(i) for i in range(1, k + 1)], self.opts))

    def acc_many(self, t: np.ndarray, theta: Any, thetadot: Any, c: float) -> np.ndarray:
        """Free thetaddot (rad/s^2) at times t (s), vectorised over t."""
        n = t.size
        f = self._maps.get_or_make(n, lambda: self.acc.map(n))
        th = np.broadcast_to(np.asarray(theta, dtype=float), (n,))
        thd = np.broadcast_to(np.asarray(thetadot, dtype=float), (n,))
        return np.asarray(f(t[None, :], th[None, :], thd[None, :], c)).ravel()


class _Runner:
    """State machine of one simulation: free flight, bounces, resting at an end."""

    def __init__(self, integ: _Cvodes, t_eval: np.ndarray, c: float, stops: EndStops,
                 event_tol: float, chunk: int, max_events: int):
        self.integ, self.t, self.c, self.stops = integ, t_eval, c, stops
        self.event_tol, self.chunk, self.max_events = event_tol, chunk, max_events
        n = t_eval.size
        self.theta, self.theta_dot = np.empty(n), np.empty(n)
        self.resting = np.zeros(n, dtype=bool)
        self.events: list[TrayEvent] = []
        self.n_calls = 0
        # uniform[j]: t[j+1] - t[j] equals t[j] - t[j-1] (so a chunk may run on past j)
        dt = np.diff(t_eval)
        self.uniform = np.zeros(n, dtype=bool)
        if n > 2:
            self.uniform[1:-1] = np.abs(dt[1:] - dt[:-1]) <= UNIFORM_RTOL * dt[:-1]

    # -- integration -----------------------------------------------------------
    def _call(self, k: int, x0: np.ndarray, p: list) -> np.ndarray:
        self.n_calls += 1
        try:
            return np.asarray(self.integ.chunk(k)(x0=x0, p=p)["xf"])
        except RuntimeError as exc:
            raise NoSolutionError(f"integrator failed after t = {p[1]:.6g} s: {exc}") from None

    def _integrate(self, x0: np.ndarray, ta: float, j: int, k: int) -> np.ndarray:
        """States at t[j .. j+k-1] from x0 at ta (< t[j]); the t[j..] must be uniform."""
        t = self.t
        h = float(t[j + 1] - t[j]) if k > 1 else 1.0
        return self._call(k, x0, [self.c, ta, float(t[j] - ta), h]).T

    def _step(self, x0: np.ndarray, ta: float, dt: float) -> np.ndarray:
        """State at ta + dt from x0 at ta."""
        return self._call(1, x0, [self.c, ta, dt, 1.0]).ravel()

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
        d = self.stops.limit(1 if v > 0 else -1) - th
        # time to reach the end with constant acceleration: d = v s + a s^2 / 2
        disc = v * v + 2.0 * acc * d
        if v != 0 and disc >= 0:
            roots = [(-v + sq) / acc for sq in (math.sqrt(disc), -math.sqrt(disc))] \
                if acc != 0 else [d / v]
            s = min((r for r in roots if r > 0), default=math.inf)
            if math.isfinite(s):
                h = float(self.t[min(j + 1, n - 1)] - self.t[j]) or 1.0
                k_pred = int((t_cur + ARRIVAL_STRETCH * s + ARRIVAL_MARGIN_S - self.t[j]) / h) + 2
                k = min(k, max(k_pred, MIN_CHUNK))
        return max(k, 1)

    # -- events -----------------------------------------------------------------
    def _first_crossing(self, ta: float, xa: np.ndarray, ts: np.ndarray,
                        xs: np.ndarray) -> Optional[tuple[int, int]]:
        """First interval k (from ts[k-1], or ta, to ts[k]) where theta leaves the tray,
        with the side (-1 lower, +1 upper). Samples beyond an end count, and so do
        intervals whose cubic Hermite interpolant pokes out (confirmed by the quintic
        at location)."""
        th, thd = xs[:, 0], xs[:, 1]
        lower, upper = self.stops.lower, self.stops.upper
        lo, hi = lower - SLACK, upper + SLACK
        beyond = (th > hi) | (th < lo)
        first = int(np.argmax(beyond)) if beyond.any() else th.size
        # intervals before `first` whose end points come within h |thetadot| of an end
        tp = np.r_[ta, ts[:first]]
        thp = np.r_[xa[0], th[:first]]
        vp = np.abs(np.r_[xa[1], thd[:first]])
        if first:
            reach = np.diff(tp) * np.maximum(vp[:-1], vp[1:])
            near = np.flatnonzero((np.maximum(thp[:-1], thp[1:]) + reach > upper)
                                  | (np.minimum(thp[:-1], thp[1:]) - reach < lower))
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
                side: int) -> Optional[tuple[float, np.ndarray]]:
        """Time and state where theta reaches the end ``side`` between ta and tb.

        First guess from the quintic Hermite interpolant (theta, thetadot and
        thetaddot at both ends), then Newton steps on the integrated theta (usually
        one single-interval integration); the last step is taken in closed form once
        the error it leaves, ``|thetaddot| dt^2 / (2 |thetadot|)``, is within
        ``event_tol``. None if the quintic does not cross (a false alarm of the
        cubic check).
        """
        limit = self.stops.limit(side)
        acc = np.asarray(self.integ.acc2(np.array([[ta, tb]]),
                                         np.array([[float(xa[0]), float(xb[0])]]),
                                         np.array([[float(xa[1]), float(xb[1])]]),
                                         self.c)).ravel()
        poly = _quintic_hermite(tb - ta, xa, acc[0], xb, acc[1])
        u = _first_root(poly, limit, side)
        if u is None:
            if not self.stops.outside(xb[0]):
                return None
            u = 1.0
        h = tb - ta
        t_ev = ta + u * h
        curvature = np.polyder(poly[::-1], 2)
        for _ in range(MAX_NEWTON):
            x = self._step(xa, ta, t_ev - ta) if t_ev > ta else xa.copy()
            r = x[0] - limit
            if x[1] == 0 or abs(r) <= SLACK:
                break
            dt = r / x[1]
            u_ev = min(max((t_ev - dt - ta) / h, 0.0), 1.0)
            acc_ev = float(np.polyval(curvature, u_ev)) / (h * h)
            if abs(acc_ev) * dt * dt <= 2.0 * abs(x[1]) * self.event_tol:
                # the last Newton step in closed form: the remainder is thetaddot dt^2 / 2
                t_ev -= dt
                x = np.array([limit, x[1] - dt * acc_ev])
                break
            t_ev = min(max(t_ev - dt, ta), tb)
        return t_ev, np.array([limit, x[1]])

    def _record(self, events: list[TrayEvent]) -> None:
        self.events.extend(events)
        if len(self.events) > self.max_events:
            raise NoSolutionError(f"more than {self.max_events} tray-end events by "
                                  f"t = {events[-1].time:.6g} s (raise max_events or rest_speed)")

    def _free_acc(self, t: Any, theta: float) -> np.ndarray:
        """Free thetaddot (rad/s^2) of a ball at rest at theta (rad), at times t (s)."""
        return self.integ.acc_many(np.atleast_1d(np.asarray(t, dtype=float)), theta, 0.0,
                                   self.c)

    # -- main loop ----------------------------------------------------------------
    def run(self, theta0: float, thetadot0: float) -> None:
        """Fill theta, theta_dot, resting and the events over the output times."""
        t, n = self.t, self.t.size
        t0 = float(t[0])
        theta, rate, side, events = self.stops.start(
            t0, theta0, thetadot0, lambda th: float(self._free_acc(t0, th)[0]))
        self._record(events)
        x = np.array([theta, rate], dtype=float)
        resting, end = side != 0, side
        self.theta[0], self.theta_dot[0], self.resting[0] = x[0], x[1], resting
        t_cur, j = t0, 1  # x holds at t_cur; t[j] is the next output time
        acc = 0.0
        while j < n:
            if resting:
                t_cur, x, j, resting = self._advance_rest(t_cur, x, j, end)
                continue
            k = self._chunk_length(j, x, t_cur, acc)
            xs = self._integrate(x, t_cur, j, k)
            hit = self._first_crossing(t_cur, x, t[j:j + k], xs)
            found = None
            if hit is not None:
                i, end = hit
                ta, xa = (t_cur, x) if i == 0 else (float(t[j + i - 1]), xs[i - 1].copy())
                found = self._locate(ta, xa, float(t[j + i]), xs[i], end)
            if found is None:  # no crossing, or the cubic check's false alarm
                self.theta[j:j + k], self.theta_dot[j:j + k] = xs[:, 0], xs[:, 1]
                if k >= 2:
                    acc = float((xs[-1, 1] - xs[-2, 1]) / (t[j + k - 1] - t[j + k - 2]))
                t_cur, x, j = float(t[j + k - 1]), xs[-1].copy(), j + k
                continue
            self.theta[j:j + i], self.theta_dot[j:j + i] = xs[:i, 0], xs[:i, 1]
            t_ev, x_ev = found
            v_out, resting, events = self.stops.hit(t_ev, float(x_ev[1]), end,
                                                    float(self._free_acc(t_ev, x_ev[0])[0]))
            self._record(events)
            x = np.array([x_ev[0], 0.0 if resting else v_out])
            acc = 0.0
            t_cur, j = t_ev, j + i
            while j < n and t[j] <= t_cur:  # event exactly on a sample
                self.theta[j], self.theta_dot[j], self.resting[j] = x[0], x[1], resting
                j += 1

    def _advance_rest(self, t_cur: float, x: np.ndarray, j: int, side: int):
        """Hold the ball at the end ``side`` until its free acceleration points away."""
        n = self.t.size
        j1 = min(j + self.chunk, n)
        ts = self.t[j:j1]
        leave = np.flatnonzero(pushes(side, self._free_acc(ts, x[0])) < 0)
        if leave.size == 0:
            self.theta[j:j1], self.theta_dot[j:j1], self.resting[j:j1] = x[0], 0.0, True
            return float(ts[-1]), x, j1, True
        k = int(leave[0])
        self.theta[j:j + k], self.theta_dot[j:j + k], self.resting[j:j + k] = x[0], 0.0, True
        ta = t_cur if k == 0 else float(ts[k - 1])
        tb = float(ts[k])
        if pushes(side, float(self._free_acc(ta, x[0])[0])) < 0:
            t_leave = ta
        else:
            t_leave = brentq(lambda s: -pushes(side, float(self._free_acc(s, x[0])[0])), ta, tb,
                             xtol=self.event_tol)
        self._record([self.stops.leave(t_leave, side)])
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


class CvodesEngine(Engine):
    """Base of the CVODES methods: ``multistep`` and ``iteration`` name its scheme."""

    multistep = iteration = ""

    def run(self, t_eval: np.ndarray, theta0: float, thetadot0: float, c: float) -> EngineResult:
        """Integrate from theta0 (rad), thetadot0 (rad/s) at ``t_eval[0]`` over ``t_eval`` (s)
        with rolling resistance c (N m s/rad), in chunks of at most ``settings.chunk_s``."""
        s = self.settings
        opts = {"abstol": float(s.atol), "reltol": float(s.rtol), "max_num_steps": MAX_NUM_STEPS,
                "linear_multistep_method": self.multistep,
                "nonlinear_solver_iteration": self.iteration}
        integ = cached_on_spline(self.spline, (id(self.dyn), tuple(sorted(opts.items()))),
                                 self.dyn, lambda: _Cvodes(self.dyn, self.spline, opts))
        dt = float(np.median(np.diff(t_eval))) if t_eval.size > 1 else 1.0
        chunk = max(1, int(round(s.chunk_s / dt)))
        runner = _Runner(integ, t_eval, c, self.stops, s.event_tol, chunk, s.max_events)
        runner.run(theta0, thetadot0)
        return EngineResult(theta=runner.theta, theta_dot=runner.theta_dot,
                            resting=runner.resting, events=runner.events,
                            n_calls=runner.n_calls)


class BDF(CvodesEngine):
    """CVODES variable-order BDF with Newton iterations (stiff-capable)."""

    name = multistep = "bdf"
    iteration = "newton"


class Adams(CvodesEngine):
    """CVODES variable-order Adams with functional iterations."""

    name = multistep = "adams"
    iteration = "functional"


__all__ = ["BDF", "Adams", "CvodesEngine"]
