"""Simulating the ball in the tilting tray: integration and end-stop events.

:func:`simulate_tray` integrates the theta equation of
:mod:`coretray_cli.tray.dynamics` with the tilt phi(t) prescribed, using
SUNDIALS CVODES through casadi (variable-order, error-controlled; BDF with
Newton iterations by default, so stiff designs are handled, or Adams). The
right-hand side, including the smoothed tilt spline, is a casadi expression
graph evaluated in C: no Python runs inside the integrator.

Integration proceeds in chunks of output samples (about ``chunk_s`` seconds).
After each chunk the samples are checked for a crossing of a tray end (also
between samples, by the cubic Hermite interpolant); a crossing is located by
Brent's method on a single-interval integration to ``event_tol`` seconds. At
the end ``thetadot`` is reversed and scaled by the coefficient of restitution
``e``. When the rebound speed falls below ``rest_speed`` while the ball is
pushed into the end, the ball rests there (theta at the limit, thetadot = 0)
until its free acceleration points away again ("leave"), so a decaying
bounce sequence cannot stall the run. Every bounce, rest and leave is
recorded as an event (time, theta, kind, thetadot before and after).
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
from coretray_cli.tray.tilt import TiltInput, TiltSpline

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
    """CVODES integrators of one (dynamics, tilt spline, options) triple.

    The DAE is written in a scaled time ``tau in [0, 1]``, ``t = t0 + S tau``, with
    parameters ``p = [c, t0, S]``, so one integrator serves every interval of the
    same relative output grid.
    """

    def __init__(self, dyn: TrayDynamics, spline: TiltSpline, opts: dict):
        self.dyn, self.spline, self.opts = dyn, spline, opts
        x, p, tau = ca.MX.sym("x", 2), ca.MX.sym("p", 3), ca.MX.sym("tau")
        t = ca.fmin(ca.fmax(p[1] + p[2] * tau, spline.t_start), spline.t_end)
        f_phi, f_phid, f_phidd = spline.casadi_functions()
        acc = dyn.theta_ddot(x[0], x[1], f_phi(t), f_phid(t), f_phidd(t), p[0])
        self.dae = {"x": x, "p": p, "t": tau, "ode": p[2] * ca.vertcat(x[1], acc)}
        self._grids: dict[tuple, ca.Function] = {}
        self.one = self.grid((1.0,))

    def grid(self, fractions: tuple) -> ca.Function:
        f = self._grids.get(fractions)
        if f is None:
            if len(self._grids) > 16:
                self._grids = {k: v for k, v in self._grids.items() if k == (1.0,)}
            f = ca.integrator("tray", "cvodes", self.dae, 0.0, list(fractions), self.opts)
            self._grids[fractions] = f
        return f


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
        self.dyn, self.spline = integ.dyn, integ.spline
        n = t_eval.size
        self.theta, self.theta_dot = np.empty(n), np.empty(n)
        self.resting = np.zeros(n, dtype=bool)
        self.events: list[TrayEvent] = []
        self.n_calls = 0

    # -- helpers -------------------------------------------------------------
    def _free_acc(self, t: Any, theta: Any, thetadot: Any) -> np.ndarray:
        s = self.spline
        return self.dyn.theta_ddot_num(theta, thetadot, s.phi(t), s.phi_dot(t),
                                       s.phi_ddot(t), self.c)

    def _step(self, x0: np.ndarray, t0: float, dt: float) -> np.ndarray:
        self.n_calls += 1
        try:
            r = self.integ.one(x0=x0, p=[self.c, t0, dt])
        except RuntimeError as exc:
            raise NoSolutionError(f"integrator failed near t = {t0:.6g} s: {exc}") from None
        return np.asarray(r["xf"]).ravel()

    def _run_grid(self, x0: np.ndarray, i0: int, i1: int) -> np.ndarray:
        """States at t[i0+1 .. i1] from x0 at t[i0] (shape (i1 - i0, 2))."""
        t0, span = self.t[i0], self.t[i1] - self.t[i0]
        frac = tuple(np.round((self.t[i0 + 1:i1 + 1] - t0) / span, 12).tolist())
        f = self.integ.grid(frac)
        self.n_calls += 1
        try:
            r = f(x0=x0, p=[self.c, t0, span])
        except RuntimeError as exc:
            raise NoSolutionError(f"integrator failed between t = {t0:.6g} and "
                                  f"{t0 + span:.6g} s: {exc}") from None
        return np.asarray(r["xf"]).T

    def _outside(self, theta: float) -> int:
        tol = 1e-12
        return -1 if theta < self.lo - tol else (1 if theta > self.hi + tol else 0)

    def _first_crossing(self, ta: float, xa: np.ndarray, ts: np.ndarray,
                        xs: np.ndarray) -> Optional[tuple[int, int, np.ndarray]]:
        """First interval k (from ts[k-1], or ta, to ts[k]) where theta leaves the tray.

        Returns ``(k, side, poly)``: side -1 lower / +1 upper end, ``poly`` the quintic
        Hermite interpolant of theta on the interval (in u = (t - t_start) / h).
        Candidates are samples beyond an end and intervals whose cubic Hermite
        interpolant pokes out; the quintic (with thetaddot) confirms the latter.
        """
        tp = np.r_[ta, ts]
        xp = np.vstack([xa, xs])
        th0, th1 = xp[:-1, 0], xp[1:, 0]
        h = np.diff(tp)
        out = np.where(th1 < self.lo - 1e-12, -1, np.where(th1 > self.hi + 1e-12, 1, 0))
        # Only intervals that could reach an end need the Hermite test.
        reach = h * (np.abs(xp[:-1, 1]) + np.abs(xp[1:, 1]))
        near = np.flatnonzero((np.maximum(th0, th1) + reach > self.hi)
                              | (np.minimum(th0, th1) - reach < self.lo))
        low = np.zeros(h.size, dtype=bool)
        high = np.zeros(h.size, dtype=bool)
        if near.size:
            u = np.linspace(0.1, 0.9, 9)[None, :]
            h00, h10 = 2 * u ** 3 - 3 * u ** 2 + 1, u ** 3 - 2 * u ** 2 + u
            h01, h11 = -2 * u ** 3 + 3 * u ** 2, u ** 3 - u ** 2
            hn = h[near, None]
            th = (h00 * th0[near, None] + h10 * hn * xp[near, 1:2] + h01 * th1[near, None]
                  + h11 * hn * xp[near + 1, 1:2])
            low[near] = (th < self.lo - 1e-12).any(axis=1)
            high[near] = (th > self.hi + 1e-12).any(axis=1)
        for k in np.flatnonzero((out != 0) | low | high):
            acc = self._free_acc(tp[k:k + 2], xp[k:k + 2, 0], xp[k:k + 2, 1])
            poly = _quintic_hermite(float(h[k]), xp[k], acc[0], xp[k + 1], acc[1])
            side = int(out[k]) if out[k] else (-1 if low[k] else 1)
            if out[k] or _first_root(poly, self.lo if side < 0 else self.hi, side) is not None:
                return int(k), side, poly
        return None

    def _locate(self, ta: float, xa: np.ndarray, tb: float, side: int,
                poly: np.ndarray) -> tuple[float, np.ndarray, str]:
        """Time and state where theta reaches the end ``side`` between ta and tb.

        First guess from the quintic Hermite interpolant, then Newton on the
        integrated theta (two or three single-interval integrations).
        """
        limit = self.lo if side < 0 else self.hi
        u = _first_root(poly, limit, side)
        t_ev = ta + (1.0 if u is None else u) * (tb - ta)
        x = xa.copy()
        for _ in range(8):
            x = self._step(xa, ta, t_ev - ta) if t_ev > ta else xa.copy()
            r = x[0] - limit
            # |r| <= 1e-11 rad is a time error below 1e-11 / |thetadot| s: done
            if abs(r) <= 1e-11 or x[1] == 0:
                break
            t_ev = min(max(t_ev - r / x[1], ta), tb)
        return t_ev, np.array([limit, x[1]]), ("lower" if side < 0 else "upper")

    def _record(self, ev: TrayEvent) -> None:
        self.events.append(ev)
        if len(self.events) > self.max_events:
            raise NoSolutionError(f"more than {self.max_events} tray-end events by "
                                  f"t = {ev.time:.6g} s (raise max_events or rest_speed)")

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

    # -- main loop -----------------------------------------------------------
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
        t_cur, j = float(t[0]), 1  # state x holds at t_cur; t[j] is the next output time
        while j < n:
            if resting:
                t_cur, x, j, resting = self._advance_rest(t_cur, x, j, end)
                continue
            on_grid = t_cur == t[j - 1]
            j1 = min(j - 1 + self.chunk, n - 1) if on_grid else j
            if on_grid:
                xs = self._run_grid(x, j - 1, j1)
            else:
                xs = self._step(x, t_cur, t[j] - t_cur)[None, :]
            hit = self._first_crossing(t_cur, x, t[j:j1 + 1], xs)
            if hit is None:
                self.theta[j:j1 + 1], self.theta_dot[j:j1 + 1] = xs[:, 0], xs[:, 1]
                t_cur, x, j = float(t[j1]), xs[-1].copy(), j1 + 1
                continue
            k, side, poly = hit
            self.theta[j:j + k], self.theta_dot[j:j + k] = xs[:k, 0], xs[:k, 1]
            ta, xa = (t_cur, x) if k == 0 else (float(t[j + k - 1]), xs[k - 1].copy())
            t_ev, x_ev, end = self._locate(ta, xa, float(t[j + k]), side, poly)
            x, resting = self._bounce(t_ev, x_ev, end)
            t_cur, j = t_ev, j + k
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
                  method: str = "bdf", chunk_s: float = 2.0, rest_speed: float = 1e-3,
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
    rtol, atol : CVODES relative and absolute tolerances (rad, rad/s).
    method : "bdf" (stiff-capable, Newton iterations) or "adams".
    chunk_s : output samples integrated per integrator call (s).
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
    if method not in ("bdf", "adams"):
        raise ValueError("method must be 'bdf' or 'adams'")

    spline = _as_spline(tilt, float(t_eval[0]), float(t_eval[-1]))
    slack = 1e-9 * max(1.0, abs(spline.t_end))
    if t_eval[0] < spline.t_start - slack or t_eval[-1] > spline.t_end + slack:
        raise InputError(f"output times [{t_eval[0]:.6g}, {t_eval[-1]:.6g}] s reach outside "
                         f"the tilt log [{spline.t_start:.6g}, {spline.t_end:.6g}] s",
                         field="t_eval")
    dyn = dynamics if dynamics is not None else tray_dynamics(cfg)
    opts = {"abstol": float(atol), "reltol": float(rtol), "max_num_steps": 200000,
            "linear_multistep_method": method,
            "nonlinear_solver_iteration": "newton" if method == "bdf" else "functional"}
    integ = _integrators(dyn, spline, opts)
    dt = float(np.median(np.diff(t_eval))) if t_eval.size > 1 else 1.0
    chunk = max(1, int(round(chunk_s / dt)))
    runner = _Runner(integ, t_eval, c, (lo, hi), float(cfg.tray.restitution), rest_speed,
                     event_tol, chunk, max_events)
    runner.run(float(theta0), float(thetadot0))

    theta, theta_dot = runner.theta, runner.theta_dot
    phi, phid, phidd = spline.phi(t_eval), spline.phi_dot(t_eval), spline.phi_ddot(t_eval)
    thdd = tau = pos = None
    if derived:
        thdd, tau = dyn.accel_and_torque_num(theta, theta_dot, phi, phid, phidd, c,
                                             runner.resting)
        pos = dyn.geometry.ball_center_world(theta, phi)
    return TraySimResult(time=t_eval, theta=theta, theta_dot=theta_dot, theta_ddot=thdd,
                         phi=phi, phi_dot=phid, phi_ddot=phidd, tilt_torque=tau,
                         ball_position=pos, events=runner.events, c=c,
                         stats={"integrator_calls": runner.n_calls, "method": method,
                                "rtol": rtol, "atol": atol})
