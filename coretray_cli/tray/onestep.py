"""Methods ``erk`` and ``rosenbrock``: one-call integration, events inside the integrator.

casadi's adaptive integrators ``erk`` (explicit Dormand-Prince 5(4) pair) and
``rosenbrock`` (8-stage, L-stable, stiffly accurate Rosenbrock-Wanner 5(4),
for stiff designs) locate zero crossings on their dense output and restart
from a transition map. The whole run, bounces and rests included, is then a
single call into compiled code: no Python between steps or at events.

The state is augmented so that the events can be read back from the output:

    x = [theta, thetadot, rest, n, t_event, thetadot_before, thetadot_after, code]

``rest`` is -1/+1 while the ball rests at the lower/upper end (the dynamics
are then frozen), ``n`` counts events (a bounce into rest counts two: bounce
and rest), and the last event's time, rates and ``code`` (+-1 bounce, +-2
bounce into rest, +-3 leave; the sign is the end) are held until the next one.
Zero functions: theta - lower and upper - theta while free (bounce), and the
push of the free acceleration into the end while resting (leave when it turns
away). The transition applies the end-stop rule of
:mod:`coretray_cli.tray.endstop` (on casadi symbols). Output intervals with
more than one event are re-integrated on a finer grid to recover them all.

Time is warped (:mod:`coretray_cli.tray.rhs`): one integrator serves every grid
of the same length whose spacing is uniform after the first interval; other
grids get their own integrator in plain time. casadi locates an event to its
``event_tol`` in that integrator time, so ``event_tol`` (s) is divided by the
output spacing (:func:`~coretray_cli.tray.engine.tau_tolerance`). The location
on the dense output converges within two or three iterations, to rounding.

Compiled code: when the tilt has uniform breakpoints (every
:class:`~coretray_cli.tray.tilt.SmoothTilt`) and a C compiler is found, casadi
generates C (:mod:`coretray_cli.tray.codegen`) for (1) the DAE (ode and zero
functions with forward derivatives), which the ``erk`` integrator then calls,
and (2) for uniform output grids of at least ``CHUNK`` samples, the whole
``erk`` integrator over ``CHUNK`` output intervals, steps, error control, event
location and transitions included: the grid is integrated in runs of ``CHUNK``
samples (the last run re-integrated from ``CHUNK`` samples before the end), each
restarting its step size control from the state at its first sample. The tilt
enters that code as data (its polynomial table, read through a pointer set
before each call), and the tray ends, restitution and rest speed are
parameters, so one library per tray design (and, for the integrator,
tolerances and table capacity) serves every tilt log. Without a compiler the
same integrators run in casadi's virtual machine, with the same results to the
integration tolerance.
"""

from __future__ import annotations

import contextlib
import threading
from typing import Any, Callable, Optional

import casadi as ca
import numpy as np

from coretray_cli.cache import BoundedCache
from coretray_cli.errors import NoSolutionError
from coretray_cli.tray.codegen import (Library, compile_enabled, compiled_library, quiet_stderr,
                                       table_capacity)
from coretray_cli.tray.endstop import CASADI, EndStops, TrayEvent, pushes, rebound
from coretray_cli.tray.engine import (UNIFORM_RTOL, Engine, EngineResult, cached_on_spline,
                                      tau_tolerance)
from coretray_cli.tray.rhs import FreeAcceleration, warp_rate, warped_time

#: Length of the augmented state.
NX = 8
#: Deepest refinement of an output interval that holds several events.
MAX_REFINE = 4
#: Sub-intervals per refinement.
REFINE_POINTS = 32
#: Output intervals per call of the generated integrator (uniform grids at least this long).
CHUNK = 1024
#: Integrator steps allowed per call before it gives up (then "auto" tries rosenbrock).
MAX_NUM_STEPS = 100000
#: Codes of the last event in the augmented state (times the side: -1 lower, +1 upper).
BOUNCE, BOUNCE_INTO_REST, LEAVE = 1, 2, 3


class _Integrators:
    """Integrators with in-integrator events for one (dynamics, tilt, end stops, options)."""

    def __init__(self, dyn: Any, spline: Any, stops: EndStops, plugin: str, rtol: float,
                 atol: float, max_events: int, compiled: Optional[bool] = None):
        self.dyn, self.spline, self.stops, self.plugin = dyn, spline, stops, plugin
        table = getattr(spline, "table", None)
        if compiled is None:
            compiled = plugin == "erk" and table is not None and compile_enabled()
        self.table = table if compiled else None
        self.lib: Optional[Library] = None
        self.coef: Optional[np.ndarray] = None
        self.capacity = 0
        if self.table is not None:
            # p = [c, t_a, delta, h, t_start, t_end, t0, dk, n, lower, upper, e,
            # rest_speed]; the coefficients are read from memory the library points
            # to (copying them per call would cost more than the right-hand side)
            self.p_tail = np.array([spline.t_start, spline.t_end, table.t0, table.dk,
                                    float(table.n), stops.lower, stops.upper, stops.e,
                                    stops.rest_speed])
            self.coef = np.ascontiguousarray(table.coef.ravel(), dtype=float)
            self.capacity = table_capacity(self.coef.size)
        else:
            self.p_tail = np.zeros(0)
        self._build(4 + self.p_tail.size)
        self.opts = {"abstol": float(atol), "reltol": float(rtol),
                     "max_num_steps": MAX_NUM_STEPS, "transition": self.transition,
                     "max_events": int(max_events)}
        self.acc_fun = FreeAcceleration(dyn, spline).function()
        self.oracle: Any = self.dae
        if self.table is not None:
            key = (id(dyn), self.capacity)
            self.lib = compiled_library(lambda: _dae_functions(self.dae), "tray_dae",
                                        self.capacity, key, dyn)
            if self.lib is not None and not self._probe():
                self.lib = None
            if self.lib is None:  # no compiler: the virtual machine, short parameters
                self.table, self.coef, self.p_tail = None, None, np.zeros(0)
                self._build(4)
                self.opts["transition"] = self.transition
                self.oracle = self.dae
            else:
                self.oracle = self.lib.fun
        self.compiled = self.lib is not None
        self._grids = BoundedCache(16)   # integrators by output grid and event tolerance
        self._chunks = BoundedCache(4)   # generated CHUNK integrators by event tolerance
        self.n_calls = 0

    def _build(self, n_p: int) -> None:
        """The DAE (ode, zero functions) and the event transition maps with parameters p
        of length n_p (4; or 13 with the tilt table in memory and the tray ends,
        restitution and rest speed in p, so compiled code depends on the tray design
        only). ``transition`` evaluates the tilt by the spline, ``transition_c`` (for
        generated code) by the table."""
        self.rhs = FreeAcceleration(self.dyn, self.spline, self.table, self.capacity)
        x, p, tau = ca.MX.sym("x", NX), ca.MX.sym("p", n_p), ca.MX.sym("tau")
        lo, hi = (p[9], p[10]) if n_p > 4 else (self.stops.lower, self.stops.upper)
        t = warped_time(tau, p)
        dt_dtau = warp_rate(tau, p)
        free = 1 - ca.fabs(x[2])
        acc = self.rhs(t, x[0], x[1], p[0], p)
        acc_rest = self.rhs(t, x[0], 0, p[0], p)
        ode = ca.vertcat(dt_dtau * free * x[1], dt_dtau * free * acc, ca.MX.zeros(NX - 2))
        zero = ca.vertcat(ca.if_else(x[2] == 0, x[0] - lo, 1),
                          ca.if_else(x[2] == 0, hi - x[0], 1),
                          ca.if_else(x[2] != 0, pushes(x[2], acc_rest), 1, True))
        self.dae = {"x": x, "p": p, "t": tau, "ode": ode, "zero": zero}
        self.transition = self._transition(n_p, table=False)
        self.transition_c = self._transition(n_p, table=True) if n_p > 4 else None

    def _transition(self, n_p: int, table: bool) -> ca.Function:
        """The state after event ``index`` (0 lower end, 1 upper end, 2 leave)."""
        idx, te, xe = ca.MX.sym("index"), ca.MX.sym("t"), ca.MX.sym("x", NX)
        ze, pe, ue = ca.MX.sym("z", 0), ca.MX.sym("p", n_p), ca.MX.sym("u", 0)
        s = self.stops
        lo, hi = (pe[9], pe[10]) if n_p > 4 else (s.lower, s.upper)
        e, rest_speed = (pe[11], pe[12]) if n_p > 4 else (s.e, s.rest_speed)
        t_ev = warped_time(te, pe)
        is_lo, is_leave = idx == 0, idx == 2
        side = ca.if_else(is_lo, -1, 1)
        limit = ca.if_else(is_lo, lo, hi)
        v_in = xe[1]
        acc_w = self.rhs(t_ev, limit, 0, pe[0], pe if table else None)
        v_out, rest = rebound(v_in, acc_w, side, e, rest_speed, CASADI)
        n_ev = ca.if_else(rest, 2, 1)
        bounce = ca.vertcat(limit, ca.if_else(rest, 0, v_out), ca.if_else(rest, side, 0),
                            xe[3] + n_ev, t_ev, v_in, v_out,
                            side * ca.if_else(rest, BOUNCE_INTO_REST, BOUNCE))
        leave = ca.vertcat(xe[0], 0, 0, xe[3] + 1, t_ev, 0, 0, LEAVE * xe[2])
        post = ca.if_else(is_leave, leave, bounce)
        return ca.Function("transition", [idx, te, xe, ze, pe, ue],
                           [post, ca.MX(0, 1)], ca.event_in(), ca.event_out())

    def _probe(self) -> bool:
        """Whether the compiled DAE reads this tilt's table: its thetaddot at a few
        states equals the virtual machine's (spline) to rounding."""
        t = np.linspace(self.spline.t_start, self.spline.t_end, 5)
        p = np.r_[0.01, 0.0, 1.0, 1.0, self.p_tail]
        with self.lib.lock:
            self.lib.point_to(self.coef)
            for ti, th in zip(t, np.linspace(self.stops.lower, self.stops.upper, 5) * 0.9):
                x = np.zeros(NX)
                x[0], x[1] = th, 0.3
                got = float(self.lib.fun(ti, x, [], p, [])[0][1])
                want = float(self.acc_fun(ti, th, 0.3, 0.01))
                if not abs(got - want) <= 1e-9 * max(1.0, abs(want)):
                    return False
        return True

    def _integrator(self, key: Any, tout: Callable[[], list], tol: float) -> "_Buffered":
        """The integrator for output times ``tout()`` and event tolerance ``tol``
        (integrator time), built on a cache miss."""
        def make() -> _Buffered:
            times = tout()
            opts = dict(self.opts, event_tol=tol)
            if self.plugin == "rosenbrock":
                opts["control_group_size"] = [len(times)]
            with quiet_stderr():
                fun = ca.integrator("tray_events", self.plugin, self.oracle, 0.0, times, opts)
            return _Buffered(fun, len(times), 4 + self.p_tail.size, self.lib, self.coef,
                             self.p_tail)
        return self._grids.get_or_make((key, tol), make)

    def integrate(self, x0: np.ndarray, t: np.ndarray, c: float, event_tol: float) -> np.ndarray:
        """Augmented states (NX, len(t) - 1) at t[1:] (s) from x0 at t[0], events located
        to ``event_tol`` (s)."""
        n = t.size - 1
        delta = float(t[1] - t[0])
        h = float(t[2] - t[1]) if n > 1 else 1.0
        tail = np.diff(t[1:])
        if n <= 1 or np.all(np.abs(tail - h) <= UNIFORM_RTOL * h):
            tol = tau_tolerance(event_tol, delta if n <= 1 else max(delta, h))
            if n >= CHUNK and self.compiled and abs(delta - h) <= UNIFORM_RTOL * h:
                return self._integrate_chunks(x0, t, c, h, tol)
            f = self._integrator(("warp", n), lambda: [float(i) for i in range(1, n + 1)], tol)
            p = [c, float(t[0]), delta, h]
        else:  # a grid of its own, in plain time
            rel = tuple(np.round(t[1:] - t[0], 12).tolist())
            f = self._integrator(("grid", rel), lambda: list(rel), tau_tolerance(event_tol, 1.0))
            p = [c, float(t[0]), 1.0, 1.0]
        self.n_calls += 1
        try:
            return f(x0, p)
        except RuntimeError as exc:
            raise NoSolutionError(f"integrator ({self.plugin}) failed between t = "
                                  f"{t[0]:.6g} and {t[-1]:.6g} s: {exc}") from None

    def _integrate_chunks(self, x0: np.ndarray, t: np.ndarray, c: float, h: float,
                          tol: float) -> np.ndarray:
        """Uniform grid, at least CHUNK samples: runs of CHUNK samples by the generated
        integrator (the last one re-run from CHUNK samples before the end). Each run
        restarts the step size control from the state at its first sample (same
        tolerance)."""
        n = t.size - 1
        chunk = self._chunks.get_or_make(tol, lambda: self._chunk_integrator(tol))
        if chunk is None:
            f = self._integrator(("warp", n), lambda: [float(i) for i in range(1, n + 1)], tol)
            starts = [(0, f)]
        else:  # the last run overlaps the one before, ending on the last sample
            starts = [(j, chunk) for j in range(0, n - CHUNK + 1, CHUNK)]
            if starts[-1][0] + CHUNK < n:
                starts.append((n - CHUNK, chunk))
        out = np.empty((NX, n))
        for j, f in starts:
            x = x0 if j == 0 else out[:, j - 1]
            self.n_calls += 1
            try:
                res = f(x, [c, float(t[j]), h, h])
            except RuntimeError as exc:
                raise NoSolutionError(f"integrator ({self.plugin}) failed after t = "
                                      f"{t[j]:.6g} s: {exc}") from None
            out[:, j:j + res.shape[1]] = res
        return out

    def _chunk_integrator(self, tol: float) -> Optional["_Buffered"]:
        """The whole erk integrator over CHUNK uniform output intervals, events and
        transitions included, as generated C (one library per tray design, tolerance
        and table capacity); None if it cannot be built."""
        opts = dict(self.opts, event_tol=tol)
        key = (id(self.dyn), self.capacity,
               tuple(sorted((k, v) for k, v in opts.items() if k != "transition")))
        opts["transition"] = self.transition_c
        lib = compiled_library(lambda: [_integrator_function(self.dae, opts)],
                               "tray_events", self.capacity, key, self.dyn)
        return None if lib is None else _Buffered(lib.fun, CHUNK, 4 + self.p_tail.size, lib,
                                                  self.coef, self.p_tail)

    def free_acc(self, t: float, theta: float, c: float) -> float:
        """thetaddot (rad/s^2) of a ball at rest (thetadot = 0) at time t (s)."""
        return float(self.acc_fun(t, theta, 0.0, c))


class _Buffered:
    """An integrator evaluated through casadi's FunctionBuffer: numpy in, numpy out,
    without converting the (NX, N) output through Python lists."""

    def __init__(self, fun: ca.Function, n: int, n_p: int = 4, lib: Optional[Library] = None,
                 coef: Optional[np.ndarray] = None, tail: Optional[np.ndarray] = None):
        self.fun, self.lib, self.coef = fun, lib, coef
        self.x0 = np.zeros(NX)
        self.p = np.zeros(n_p)
        if tail is not None:
            self.p[4:] = tail
        self.out = np.zeros((n, NX))  # row-major (n, NX) is casadi's column-major (NX, n)
        self.lock = threading.Lock()
        self.buf, self.eval = fun.buffer()
        self.buf.set_arg(0, memoryview(self.x0))
        self.buf.set_arg(2, memoryview(self.p))
        self.buf.set_res(0, memoryview(self.out))

    def __call__(self, x0: np.ndarray, p: Any) -> np.ndarray:
        with self.lock, (self.lib.lock if self.lib else contextlib.nullcontext()):
            self.x0[:] = x0
            self.p[:len(p)] = p
            if self.lib is not None:
                self.lib.point_to(self.coef)
            self.eval()
            if self.buf.ret() != 0:
                raise RuntimeError("integration failed (see the integrator's statistics)")
            return self.out.T.copy()


def _dae_functions(dae: dict) -> list[ca.Function]:
    """The DAE as a Function ``tray_dae`` (integrator scheme) with its forward
    derivatives to second order (what the integrators ask of an external)."""
    z, u = ca.MX.sym("z", 0), ca.MX.sym("u", 0)
    fun = ca.Function("tray_dae", [dae["t"], dae["x"], z, dae["p"], u],
                      [dae["ode"], ca.MX(0, 1), ca.MX(0, 1), dae["zero"]],
                      ca.dyn_in(), ca.dyn_out())
    fwd = fun.forward(1)
    return [fun, fwd, fwd.forward(1)]


def _integrator_function(dae: dict, opts: dict) -> ca.Function:
    with quiet_stderr():
        return ca.integrator("tray_events", "erk", dae, 0.0,
                             [float(i) for i in range(1, CHUNK + 1)], opts)


def _decode(stops: EndStops, x: np.ndarray) -> list[TrayEvent]:
    """Events encoded in one augmented state (the last event, or a bounce + rest pair)."""
    code = int(round(x[7]))
    side = -1 if code < 0 else 1
    t, vb, va = float(x[4]), float(x[5]), float(x[6])
    if abs(code) == LEAVE:
        return [stops.leave(t, side)]
    return stops.events(t, side, vb, va, rests=abs(code) == BOUNCE_INTO_REST)


def _expected(x: np.ndarray) -> int:
    """Events counted by the last one encoded in x (a bounce into rest counts two)."""
    return 2 if abs(int(round(x[7]))) == BOUNCE_INTO_REST else 1


def _collect(integ: _Integrators, t: np.ndarray, X: np.ndarray, c: float, event_tol: float,
             events: list[TrayEvent], depth: int = 0) -> int:
    """Append the events of the augmented states X at t to ``events``, re-integrating an
    output interval with several events on a finer grid (up to MAX_REFINE times);
    return the count of events that could still not be resolved."""
    lost = 0
    jumps = np.diff(X[3])
    for k in np.flatnonzero(jumps > 0.5):
        jump = int(round(jumps[k]))
        if jump == _expected(X[:, k + 1]):
            events.extend(_decode(integ.stops, X[:, k + 1]))
            continue
        if depth >= MAX_REFINE:
            events.extend(_decode(integ.stops, X[:, k + 1]))
            lost += jump - _expected(X[:, k + 1])
            continue
        sub = np.linspace(t[k], t[k + 1], REFINE_POINTS + 1)
        Xs = np.empty((NX, sub.size))
        Xs[:, 0] = X[:, k]
        Xs[:, 1:] = integ.integrate(X[:, k], sub, c, event_tol)
        lost += _collect(integ, sub, Xs, c, event_tol, events, depth + 1)
    return lost


class OneStepEngine(Engine):
    """Base of the in-integrator methods: ``plugin`` names casadi's integrator."""

    plugin = ""

    def integrators(self) -> _Integrators:
        """The integrators of this tilt, tray and settings (cached on the tilt spline)."""
        s = self.settings
        key = ("onestep", id(self.dyn), self.stops, self.plugin, s.rtol, s.atol, s.max_events,
               compile_enabled())
        return cached_on_spline(self.spline, key, self.dyn, lambda: _Integrators(
            self.dyn, self.spline, self.stops, self.plugin, s.rtol, s.atol, s.max_events))

    def run(self, t_eval: np.ndarray, theta0: float, thetadot0: float, c: float) -> EngineResult:
        """Integrate from theta0 (rad), thetadot0 (rad/s) at ``t_eval[0]`` over ``t_eval`` (s)
        with rolling resistance c (N m s/rad): one call of the integrator."""
        integ = self.integrators()
        calls = integ.n_calls
        t0 = float(t_eval[0])
        theta, rate, side, events = self.stops.start(t0, theta0, thetadot0,
                                                     lambda th: integ.free_acc(t0, th, c))
        X = np.empty((NX, t_eval.size))
        X[:, 0] = 0.0
        X[0, 0], X[1, 0], X[2, 0] = theta, rate, side
        if t_eval.size > 1:
            X[:, 1:] = integ.integrate(X[:, 0].copy(), t_eval, c, self.settings.event_tol)
        lost = _collect(integ, t_eval, X, c, self.settings.event_tol, events)
        return EngineResult(theta=X[0].copy(), theta_dot=X[1].copy(), resting=X[2] != 0,
                            events=events, n_calls=integ.n_calls - calls,
                            events_unresolved=lost, compiled=integ.compiled)


class ExplicitRK(OneStepEngine):
    """casadi's adaptive explicit Dormand-Prince 5(4) pair ``erk`` (compiled when it can be)."""

    name = plugin = "erk"


class Rosenbrock(OneStepEngine):
    """casadi's L-stable, stiffly accurate Rosenbrock-Wanner 5(4) ``rosenbrock``."""

    name = plugin = "rosenbrock"


__all__ = ["ExplicitRK", "Rosenbrock", "OneStepEngine", "NX", "CHUNK"]
