"""One-call integration with the tray-end events inside the integrator.

casadi's adaptive integrators ``erk`` (explicit Dormand-Prince 5(4) pair) and
``rosenbrock`` (8-stage, L-stable, stiffly accurate Rosenbrock-Wanner 5(4),
for stiff designs) locate zero crossings on their dense output and restart
from a transition map. The whole run, bounces and rests included, is then a
single call into compiled code: no Python between steps or at events.

The state is augmented so that the events can be read back from the output:

    x = [theta, thetadot, rest, n, t_event, thetadot_before, thetadot_after, code]

``rest`` is -1/+1 while the ball rests at the lower/upper end (the dynamics
are then frozen), ``n`` counts events (a bounce into rest counts two: bounce
and rest), and the last event's time, rates and
``code`` (+-1 bounce, +-2 bounce into rest, +-3 leave; the sign is the end)
are held until the next one. Zero functions: theta - lower and upper - theta
while free (bounce), and ``rest * thetaddot_free`` while resting (leave when the
free acceleration turns away from the end). A bounce whose rebound speed is
below ``rest_speed`` with the ball pushed into the end becomes a rest, so a
decaying bounce sequence cannot stall the integrator. Output intervals with
more than one event are re-integrated on a finer grid to recover them all.

Output times: one integrator serves every grid of the same length whose
spacing is uniform after the first interval (time is warped as
``t = t_a + delta min(tau, 1) + h max(tau - 1, 0)``, outputs at tau = 1..K);
other grids get their own integrator.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
from typing import Any, Iterator

import casadi as ca
import numpy as np

from coretray_cli.errors import NoSolutionError

NX = 8
#: Deepest refinement of an output interval that holds several events.
MAX_REFINE = 4
#: Sub-intervals per refinement.
REFINE_POINTS = 32

_LOCK = threading.RLock()


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """Silence C-level stderr (casadi's one-off "Event support is experimental" notice)."""
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stderr.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
            yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


class NativeIntegrators:
    """Integrators with in-integrator events for one (dynamics, tilt, tray ends, options)."""

    def __init__(self, dyn: Any, spline: Any, limits: tuple[float, float], e: float,
                 rest_speed: float, plugin: str, rtol: float, atol: float,
                 max_events: int):
        self.dyn, self.spline = dyn, spline
        self.lo, self.hi = limits
        self.plugin = plugin
        lo, hi = limits
        x, p, tau = ca.MX.sym("x", NX), ca.MX.sym("p", 4), ca.MX.sym("tau")
        t = self._time(tau, p)
        dt_dtau = ca.if_else(tau <= 1, p[2], p[3])
        free = 1 - ca.fabs(x[2])
        acc = self._acc(t, x[0], x[1], p[0])
        acc_rest = self._acc(t, x[0], 0, p[0])
        ode = ca.vertcat(dt_dtau * free * x[1], dt_dtau * free * acc, ca.MX.zeros(NX - 2))
        zero = ca.vertcat(ca.if_else(x[2] == 0, x[0] - lo, 1),
                          ca.if_else(x[2] == 0, hi - x[0], 1),
                          ca.if_else(x[2] != 0, x[2] * acc_rest, 1, True))
        self.dae = {"x": x, "p": p, "t": tau, "ode": ode, "zero": zero}

        idx, te, xe = ca.MX.sym("index"), ca.MX.sym("t"), ca.MX.sym("x", NX)
        ze, pe, ue = ca.MX.sym("z", 0), ca.MX.sym("p", 4), ca.MX.sym("u", 0)
        t_ev = self._time(te, pe)
        is_lo, is_leave = idx == 0, idx == 2
        side = ca.if_else(is_lo, -1, 1)
        limit = ca.if_else(is_lo, lo, hi)
        v_in = xe[1]
        v_out = -e * v_in
        acc_w = self._acc(t_ev, limit, 0, pe[0])
        rest = ca.logic_and(ca.fabs(v_out) < rest_speed, side * acc_w >= 0)
        bounce = ca.vertcat(limit, ca.if_else(rest, 0, v_out), ca.if_else(rest, side, 0),
                            xe[3] + ca.if_else(rest, 2, 1), t_ev, v_in, v_out,
                            side * ca.if_else(rest, 2, 1))
        leave = ca.vertcat(xe[0], 0, 0, xe[3] + 1, t_ev, 0, 0, 3 * xe[2])
        post = ca.if_else(is_leave, leave, bounce)
        self.transition = ca.Function("transition", [idx, te, xe, ze, pe, ue],
                                      [post, ca.MX(0, 1)], ca.event_in(), ca.event_out())
        self.opts = {"abstol": float(atol), "reltol": float(rtol), "max_num_steps": 100000,
                     "transition": self.transition, "max_events": int(max_events),
                     "event_tol": 1e-13}
        ts, th, thd, c = (ca.MX.sym(n) for n in ("t", "theta", "thetadot", "c"))
        self.acc_fun = ca.Function("acc", [ts, th, thd, c], [self._acc(ts, th, thd, c)])
        self._cache: dict[Any, ca.Function] = {}
        self.n_calls = 0

    @staticmethod
    def _time(tau: Any, p: Any) -> Any:
        return p[1] + p[2] * ca.fmin(tau, 1) + p[3] * ca.fmax(tau - 1, 0)

    def _acc(self, t: Any, theta: Any, thetadot: Any, c: Any) -> Any:
        s = self.spline
        tc = ca.fmin(ca.fmax(t, s.t_start), s.t_end)
        tilt = s.casadi_tilt()(tc)
        return self.dyn.theta_ddot(theta, thetadot, tilt[0], tilt[1], tilt[2], c)

    def _integrator(self, key: Any, tout: Any) -> "_Buffered":
        """The integrator for output times ``tout()`` (a callable, built on a cache miss)."""
        with _LOCK:
            f = self._cache.get(key)
            if f is None:
                if len(self._cache) > 16:
                    self._cache.clear()
                times = tout()
                opts = dict(self.opts)
                if self.plugin == "rosenbrock":
                    opts["control_group_size"] = [len(times)]
                with _quiet_stderr():
                    fun = ca.integrator("tray_events", self.plugin, self.dae, 0.0, times, opts)
                f = self._cache[key] = _Buffered(fun, len(times))
        return f

    def integrate(self, x0: np.ndarray, t: np.ndarray, c: float) -> np.ndarray:
        """Augmented states (NX, len(t) - 1) at t[1:] from x0 at t[0]."""
        n = t.size - 1
        delta = float(t[1] - t[0])
        h = float(t[2] - t[1]) if n > 1 else 1.0
        tail = np.diff(t[1:])
        if n <= 1 or np.all(np.abs(tail - h) <= 1e-9 * h):
            f = self._integrator(("warp", n), lambda: [float(i) for i in range(1, n + 1)])
            p = [c, float(t[0]), delta, h]
        else:  # a grid of its own, in plain time
            rel = tuple(np.round(t[1:] - t[0], 12).tolist())
            f = self._integrator(("grid", rel), lambda: list(rel))
            p = [c, float(t[0]), 1.0, 1.0]
        self.n_calls += 1
        try:
            return f(x0, p)
        except RuntimeError as exc:
            raise NoSolutionError(f"integrator ({self.plugin}) failed between t = "
                                  f"{t[0]:.6g} and {t[-1]:.6g} s: {exc}") from None

    def free_acc(self, t: float, theta: float, c: float) -> float:
        """thetaddot (rad/s^2) of a ball at rest (thetadot = 0) at time t."""
        return float(self.acc_fun(t, theta, 0.0, c))


class _Buffered:
    """An integrator evaluated through casadi's FunctionBuffer: numpy in, numpy out,
    without converting the (NX, N) output through Python lists."""

    def __init__(self, fun: ca.Function, n: int):
        self.fun = fun
        self.x0 = np.zeros(NX)
        self.p = np.zeros(4)
        self.out = np.zeros((n, NX))  # row-major (n, NX) is casadi's column-major (NX, n)
        self.lock = threading.Lock()
        self.buf, self.eval = fun.buffer()
        self.buf.set_arg(0, memoryview(self.x0))
        self.buf.set_arg(2, memoryview(self.p))
        self.buf.set_res(0, memoryview(self.out))

    def __call__(self, x0: np.ndarray, p: Any) -> np.ndarray:
        with self.lock:
            self.x0[:] = x0
            self.p[:] = p
            self.eval()
            if self.buf.ret() != 0:
                raise RuntimeError("integration failed (see the integrator's statistics)")
            return self.out.T.copy()


def native_integrators(dyn: Any, spline: Any, limits: tuple, e: float, rest_speed: float,
                       plugin: str, rtol: float, atol: float,
                       max_events: int) -> NativeIntegrators:
    """The integrators cached on the tilt spline (they live as long as the tilt)."""
    key = ("native", id(dyn), limits, e, rest_speed, plugin, rtol, atol, max_events)
    with _LOCK:
        per = spline.__dict__.setdefault("_integrators", {})
        integ = per.get(key)
        if integ is None or integ.dyn is not dyn:
            if len(per) > 8:
                per.clear()
            integ = per[key] = NativeIntegrators(dyn, spline, limits, e, rest_speed, plugin,
                                                 rtol, atol, max_events)
    return integ


def _decode(x: np.ndarray) -> list[tuple]:
    """Events encoded in one augmented state (the last event, or a bounce + rest pair)."""
    code = int(round(x[7]))
    end = "lower" if code < 0 else "upper"
    t, vb, va = float(x[4]), float(x[5]), float(x[6])
    if abs(code) == 1:
        return [(t, "bounce", end, vb, va)]
    if abs(code) == 2:
        return [(t, "bounce", end, vb, va), (t, "rest", end, va, 0.0)]
    return [(t, "leave", end, 0.0, 0.0)]


def run_native(integ: NativeIntegrators, t_eval: np.ndarray, x0: np.ndarray, c: float,
               lo: float, hi: float, e: float) -> tuple[np.ndarray, list[tuple], int]:
    """Integrate over t_eval; return states (NX, N), events and the number of events lost.

    Events are ``(time, kind, end, thetadot_before, thetadot_after)``.
    """
    n = t_eval.size
    X = np.empty((NX, n))
    X[:, 0] = x0
    if n > 1:
        X[:, 1:] = integ.integrate(x0, t_eval, c)
    events: list[tuple] = []
    lost = _collect(integ, t_eval, X, c, events, depth=0, e=e)
    return X, events, lost


def _expected(x: np.ndarray) -> int:
    return 2 if abs(int(round(x[7]))) == 2 else 1


def _collect(integ: NativeIntegrators, t: np.ndarray, X: np.ndarray, c: float,
             events: list, depth: int, e: float) -> int:
    lost = 0
    jumps = np.diff(X[3])
    for k in np.flatnonzero(jumps > 0.5):
        jump = int(round(jumps[k]))
        if jump == _expected(X[:, k + 1]):
            events.extend(_decode(X[:, k + 1]))
            continue
        if depth >= MAX_REFINE:
            events.extend(_decode(X[:, k + 1]))
            lost += jump - _expected(X[:, k + 1])
            continue
        sub = np.linspace(t[k], t[k + 1], REFINE_POINTS + 1)
        Xs = np.empty((NX, sub.size))
        Xs[:, 0] = X[:, k]
        Xs[:, 1:] = integ.integrate(X[:, k], sub, c)
        lost += _collect(integ, sub, Xs, c, events, depth + 1, e)
    return lost


__all__ = ["NativeIntegrators", "native_integrators", "run_native", "NX"]
