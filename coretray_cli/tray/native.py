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

Compiled code: when the tilt has uniform breakpoints (every
:class:`~coretray_cli.tray.tilt.SmoothTilt`) and a C compiler is found, casadi
generates C for (1) the DAE (ode and zero functions with forward derivatives),
which the ``erk`` integrator then calls, and (2) for uniform output grids of at
least ``CHUNK`` samples, the whole ``erk`` integrator over ``CHUNK`` output
intervals, steps, error control, event location and transitions included: the
grid is integrated in runs of ``CHUNK`` samples (the last run re-integrated from
``CHUNK`` samples before the end), each restarting its step size control from
the state at its first sample. The tilt enters that code as data: its
polynomial table (:class:`~coretray_cli.tray.tilt.PolyTable`, interval found
by one division) is read through a pointer set before each call, and the tray
ends, restitution and rest speed are parameters, so one library per tray
design (and, for the integrator, tolerances and table capacity) serves every
tilt log. Libraries are compiled once (``$CC`` or gcc/cc, ``-O2
-ffp-contract=off``: no fused multiply-adds, whatever the target) and cached
under ``$CORETRAY_CACHE_DIR`` (default ``~/.cache/coretray``), named by the
hash of their source; a missing compiler, a failed build or
``CORETRAY_COMPILE=0`` falls back to casadi's virtual machine, with the same
results to the integration tolerance.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
from pathlib import Path
from typing import Any, Iterator, Optional

import casadi as ca
import numpy as np

from coretray_cli.errors import NoSolutionError

NX = 8
#: Deepest refinement of an output interval that holds several events.
MAX_REFINE = 4
#: Sub-intervals per refinement.
REFINE_POINTS = 32
#: Output intervals per call of the generated integrator (uniform grids at least this long).
CHUNK = 1024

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
                 max_events: int, compiled: Optional[bool] = None):
        self.dyn, self.spline = dyn, spline
        self.lo, self.hi = limits
        self.plugin = plugin
        table = getattr(spline, "table", None)
        if compiled is None:
            compiled = plugin == "erk" and table is not None and compile_enabled()
        self.table = table if compiled else None
        self.lib: Optional[_Library] = None
        n_p = 4
        if self.table is not None:
            # p = [c, t_a, delta, h, t_start, t_end, t0, dk, n, lower, upper, e,
            # rest_speed]; the coefficients are read from memory the library points
            # to (copying them per call would cost more than the right-hand side)
            n_p = 13
            self.p_tail = np.array([spline.t_start, spline.t_end, table.t0, table.dk,
                                    float(table.n), self.lo, self.hi, e, rest_speed])
            self.coef = np.ascontiguousarray(table.coef.ravel(), dtype=float)
            self.capacity = _capacity(self.coef.size)
        else:
            self.p_tail = np.zeros(0)
        self._build(e, rest_speed, n_p)
        self.opts = {"abstol": float(atol), "reltol": float(rtol), "max_num_steps": 100000,
                     "transition": self.transition, "max_events": int(max_events),
                     "event_tol": 1e-13}
        ts, th, thd, c = (ca.MX.sym(n) for n in ("t", "theta", "thetadot", "c"))
        self.acc_fun = ca.Function("acc", [ts, th, thd, c], [self._acc(ts, th, thd, c)])
        self.oracle: Any = self.dae
        if self.table is not None:
            key = (id(dyn), self.capacity)
            self.lib = _compiled_library(lambda: _dae_functions(self.dae), "tray_dae",
                                         self.capacity, key, dyn)
            if self.lib is not None and not self._probe():
                self.lib = None
            if self.lib is None:  # no compiler: the virtual machine, short parameters
                self.table, self.p_tail = None, np.zeros(0)
                self._build(e, rest_speed, 4)
                self.opts["transition"] = self.transition
                self.oracle = self.dae
            else:
                self.oracle = self.lib.fun
        self.compiled = self.lib is not None
        self._chunk: Any = False  # built on first use
        self._cache: dict[Any, ca.Function] = {}
        self.n_calls = 0

    def _build(self, e: float, rest_speed: float, n_p: int) -> None:
        """The DAE (ode, zero functions) and the event transition maps with parameters p
        of length n_p (4; or 13 with the tilt table in memory and the tray ends,
        restitution and rest speed in p, so compiled code depends on the tray design
        only). ``transition`` evaluates the tilt by the spline, ``transition_c`` (for
        generated code) by the table."""
        self._placeholder = None
        x, p, tau = ca.MX.sym("x", NX), ca.MX.sym("p", n_p), ca.MX.sym("tau")
        lo, hi = (p[9], p[10]) if n_p > 4 else (self.lo, self.hi)
        t = self._time(tau, p)
        dt_dtau = ca.if_else(tau <= 1, p[2], p[3])
        free = 1 - ca.fabs(x[2])
        acc = self._acc(t, x[0], x[1], p[0], p)
        acc_rest = self._acc(t, x[0], 0, p[0], p)
        ode = ca.vertcat(dt_dtau * free * x[1], dt_dtau * free * acc, ca.MX.zeros(NX - 2))
        zero = ca.vertcat(ca.if_else(x[2] == 0, x[0] - lo, 1),
                          ca.if_else(x[2] == 0, hi - x[0], 1),
                          ca.if_else(x[2] != 0, x[2] * acc_rest, 1, True))
        self.dae = {"x": x, "p": p, "t": tau, "ode": ode, "zero": zero}

        self.transition = self._transition(e, rest_speed, n_p, table=False)
        self.transition_c = (self._transition(e, rest_speed, n_p, table=True)
                             if n_p > 4 else None)

    def _transition(self, e: float, rest_speed: float, n_p: int, table: bool) -> ca.Function:
        idx, te, xe = ca.MX.sym("index"), ca.MX.sym("t"), ca.MX.sym("x", NX)
        ze, pe, ue = ca.MX.sym("z", 0), ca.MX.sym("p", n_p), ca.MX.sym("u", 0)
        lo, hi = (pe[9], pe[10]) if n_p > 4 else (self.lo, self.hi)
        e, rest_speed = (pe[11], pe[12]) if n_p > 4 else (e, rest_speed)
        t_ev = self._time(te, pe)
        is_lo, is_leave = idx == 0, idx == 2
        side = ca.if_else(is_lo, -1, 1)
        limit = ca.if_else(is_lo, lo, hi)
        v_in = xe[1]
        v_out = -e * v_in
        acc_w = self._acc(t_ev, limit, 0, pe[0], pe if table else None)
        rest = ca.logic_and(ca.fabs(v_out) < rest_speed, side * acc_w >= 0)
        bounce = ca.vertcat(limit, ca.if_else(rest, 0, v_out), ca.if_else(rest, side, 0),
                            xe[3] + ca.if_else(rest, 2, 1), t_ev, v_in, v_out,
                            side * ca.if_else(rest, 2, 1))
        leave = ca.vertcat(xe[0], 0, 0, xe[3] + 1, t_ev, 0, 0, 3 * xe[2])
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
            for ti, th in zip(t, np.linspace(self.lo, self.hi, 5) * 0.9):
                x = np.zeros(NX)
                x[0], x[1] = th, 0.3
                got = float(self.lib.fun(ti, x, [], p, [])[0][1])
                want = float(self.acc_fun(ti, th, 0.3, 0.01))
                if not abs(got - want) <= 1e-9 * max(1.0, abs(want)):
                    return False
        return True

    @staticmethod
    def _time(tau: Any, p: Any) -> Any:
        return p[1] + p[2] * ca.fmin(tau, 1) + p[3] * ca.fmax(tau - 1, 0)

    def _acc(self, t: Any, theta: Any, thetadot: Any, c: Any, p: Any = None) -> Any:
        s = self.spline
        if p is not None and self.table is not None:  # compiled: tilt table in memory
            if self._placeholder is None:
                # distinct values, so the constant is kept whole; replaced in the C source
                self._placeholder = ca.MX(ca.DM(np.linspace(1.0, 2.0, self.capacity)))
            tc = ca.fmin(ca.fmax(t, p[4]), p[5])
            tilt = self.table.casadi(tc, self._placeholder, p[6], p[7], p[8])
        else:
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
                    fun = ca.integrator("tray_events", self.plugin, self.oracle, 0.0, times,
                                        opts)
                f = self._cache[key] = _Buffered(fun, len(times), 4 + self.p_tail.size,
                                                 self.lib, self.coef if self.lib else None,
                                                 self.p_tail)
        return f

    def integrate(self, x0: np.ndarray, t: np.ndarray, c: float) -> np.ndarray:
        """Augmented states (NX, len(t) - 1) at t[1:] from x0 at t[0]."""
        n = t.size - 1
        delta = float(t[1] - t[0])
        h = float(t[2] - t[1]) if n > 1 else 1.0
        tail = np.diff(t[1:])
        if n <= 1 or np.all(np.abs(tail - h) <= 1e-9 * h):
            if n >= CHUNK and self.compiled and abs(delta - h) <= 1e-9 * h:
                return self._integrate_chunks(x0, t, c, h)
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

    def _integrate_chunks(self, x0: np.ndarray, t: np.ndarray, c: float,
                          h: float) -> np.ndarray:
        """Uniform grid, at least CHUNK samples: runs of CHUNK samples by the generated
        integrator (the last one re-run from CHUNK samples before the end). Each run
        restarts the step size control from the state at its first sample (same
        tolerance)."""
        n = t.size - 1
        chunk = self._chunk_integrator()
        if chunk is None:
            f = self._integrator(("warp", n), lambda: [float(i) for i in range(1, n + 1)])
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

    def _chunk_integrator(self) -> Optional["_Buffered"]:
        """The whole erk integrator over CHUNK uniform output intervals, events and
        transitions included, as generated C (one library per tray design, tolerance
        and table capacity); None if it cannot be built."""
        if self._chunk is False:
            key = (id(self.dyn), self.capacity, tuple(sorted(
                (k, v) for k, v in self.opts.items() if k != "transition")))
            opts = dict(self.opts)
            opts["transition"] = self.transition_c
            lib = _compiled_library(lambda: [_integrator_function(self.dae, opts)],
                                    "tray_events", self.capacity, key, self.dyn)
            self._chunk = None if lib is None else _Buffered(
                lib.fun, CHUNK, 4 + self.p_tail.size, lib, self.coef, self.p_tail)
        return self._chunk

    def free_acc(self, t: float, theta: float, c: float) -> float:
        """thetaddot (rad/s^2) of a ball at rest (thetadot = 0) at time t."""
        return float(self.acc_fun(t, theta, 0.0, c))


class _Buffered:
    """An integrator evaluated through casadi's FunctionBuffer: numpy in, numpy out,
    without converting the (NX, N) output through Python lists."""

    def __init__(self, fun: ca.Function, n: int, n_p: int = 4, lib: Optional["_Library"] = None,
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


def compile_enabled() -> bool:
    """Whether compiled right-hand sides may be used (``CORETRAY_COMPILE=0`` disables)."""
    flag = os.environ.get("CORETRAY_COMPILE", "1").strip().lower()
    return flag not in ("0", "no", "false", "off")


def cache_dir() -> Path:
    """Folder of the compiled libraries: ``$CORETRAY_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/coretray`` or ``~/.cache/coretray``."""
    env = os.environ.get("CORETRAY_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME")
    if not base:
        try:
            base = str(Path.home() / ".cache")
        except RuntimeError:  # no home directory
            base = tempfile.gettempdir()
    return Path(base) / "coretray"


def _compiler() -> Optional[str]:
    for cc in (os.environ.get("CC"), "gcc", "cc"):
        if cc and shutil.which(cc):
            return shutil.which(cc)
    return None


def _capacity(size: int) -> int:
    """Parameter room for a tilt table of ``size`` numbers: the next power of two
    (at least 4096), so tilt logs of similar length share one library."""
    return max(4096, 1 << (int(size) - 1).bit_length())


_LIBS: dict[str, "_Library"] = {}
_ORACLES: dict[Any, tuple] = {}
# no FMA contraction: the code rounds as written, like the virtual machine, whatever the target
CFLAGS = ["-O2", "-ffp-contract=off", "-fPIC", "-shared"]


class _Library:
    """A compiled DAE: the casadi external ``fun`` and the pointer to the tilt table that
    its code reads (set with :meth:`point_to` before every call, under ``lock``)."""

    def __init__(self, path: Path, name: str):
        self.fun = ca.external(name, str(path))
        self._cdll = ctypes.CDLL(str(path))  # the same loaded object casadi uses
        self._set = self._cdll.coretray_set_table
        self._set.argtypes = [ctypes.c_void_p]
        self._set.restype = None
        self.lock = threading.RLock()
        self._current: Any = None

    def point_to(self, coef: np.ndarray) -> None:
        """Let the compiled code read ``coef`` (kept alive by the caller)."""
        if self._current is not coef:
            self._set(coef.ctypes.data)
            self._current = coef


_TABLE_RE = r"static const casadi_real (casadi_c\d+)\[{n}\] =\s*\{{[^}}]*\}};"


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
    with _quiet_stderr():
        return ca.integrator("tray_events", "erk", dae, 0.0,
                             [float(i) for i in range(1, CHUNK + 1)], opts)


def _compiled_library(make: Any, name: str, capacity: int, key: Any,
                      owner: Any) -> Optional[_Library]:
    """Functions ``make()`` (the first one named ``name``) as C code, compiled on first
    use and cached on disk; None if no compiler is found or the build fails. Their
    constant of ``capacity`` numbers (the tilt-table placeholder) becomes a pointer
    set at run time. ``key`` identifies the functions in this process (a repeat
    skips code generation; ``owner``, the dynamics, is kept so ids in the key stay
    unique)."""
    with _LOCK:
        if key in _ORACLES:
            return _ORACLES[key][1]
    cc = _compiler()
    if cc is None:
        return None
    with tempfile.TemporaryDirectory(prefix="coretray-cg-") as tmp:
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        for f in make():
            cg.add(f)
        cg.generate(tmp + os.sep)
        source = (Path(tmp) / f"{name}.c").read_text()
    pattern = _TABLE_RE.format(n=capacity)
    names = sorted(set(re.findall(pattern, source)))
    if not names:
        return None
    source = re.sub(pattern, lambda m: f"static const casadi_real* {m.group(1)} = 0;", source)
    source += ("\nCASADI_SYMBOL_EXPORT void coretray_set_table(const casadi_real* p) {\n"
               + "".join(f"  {n} = p;\n" for n in names) + "}\n")
    with _LOCK:
        path = _build(source, name, cc)
        try:
            lib = _LIBS.get(str(path)) if path is not None else None
            if path is not None and lib is None:
                lib = _LIBS[str(path)] = _Library(path, name)
        except (OSError, RuntimeError, AttributeError):
            lib = None
        if len(_ORACLES) > 64:
            _ORACLES.clear()
        _ORACLES[key] = (owner, lib)
    return lib


def _build(source: str, name: str, cc: str) -> Optional[Path]:
    """The shared library of C ``source`` in the cache, compiled if missing (named by
    the hash of source, casadi version, compiler and flags); None on failure."""
    digest = hashlib.sha256((source + repr((ca.__version__, cc, CFLAGS))).encode()).hexdigest()
    path = cache_dir() / f"{name}_{digest[:24]}.so"
    if path.exists():
        return path
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=path.parent, prefix=".build-") as tmp:
            src = Path(tmp) / f"{name}.c"
            src.write_text(source)
            out = Path(tmp) / path.name
            subprocess.run([cc, *CFLAGS, str(src), "-o", str(out), "-lm"], check=True,
                           capture_output=True, timeout=120)
            os.replace(out, path)  # atomic: a concurrent build never sees half a file
    except (OSError, subprocess.SubprocessError):
        return None
    return path


_FUNCS: dict[Any, tuple] = {}


def compiled_function(fun: ca.Function, batch: int = 1) -> ca.Function:
    """``fun.map(batch)`` (``fun`` an SX Function) as compiled C code, cached like the
    DAE libraries: a C loop over ``batch`` columns. Falls back to the casadi
    ``fun.map(batch)`` when compilation is disabled or fails."""
    key = (id(fun), batch)
    with _LOCK:
        hit = _FUNCS.get(key)
        if hit is not None and hit[0] is fun:
            return hit[1]
    mapped = fun.map(batch) if batch > 1 else fun
    name = f"{fun.name()}_x{batch}"
    ins = mapped.mx_in()
    out = ca.Function(name, ins, mapped.call(ins), mapped.name_in(),
                      mapped.name_out()) if batch > 1 else fun
    result = out
    cc = _compiler() if compile_enabled() else None
    if cc is not None:
        with tempfile.TemporaryDirectory(prefix="coretray-cg-") as tmp:
            cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
            cg.add(out)
            cg.generate(tmp + os.sep)
            source = (Path(tmp) / f"{name}.c").read_text()
        with _LOCK:
            path = _build(source, name, cc)
            if path is not None:
                try:
                    result = ca.external(name, str(path))
                except RuntimeError:
                    result = out
    with _LOCK:
        if len(_FUNCS) > 64:
            _FUNCS.clear()
        _FUNCS[key] = (fun, result)  # holds fun, so its id stays unique
    return result


def native_integrators(dyn: Any, spline: Any, limits: tuple, e: float, rest_speed: float,
                       plugin: str, rtol: float, atol: float,
                       max_events: int) -> NativeIntegrators:
    """The integrators cached on the tilt spline (they live as long as the tilt)."""
    key = ("native", id(dyn), limits, e, rest_speed, plugin, rtol, atol, max_events,
           compile_enabled())
    return cached_on_spline(spline, key, dyn, lambda: NativeIntegrators(
        dyn, spline, limits, e, rest_speed, plugin, rtol, atol, max_events))


def cached_on_spline(spline: Any, key: tuple, dyn: Any, make: Any) -> Any:
    """The object ``make()`` built for ``key``, cached on the tilt spline itself.

    Integrators live as long as the tilt they read; an entry whose ``dyn`` is not
    this ``dyn`` (an ``id`` reused after garbage collection) is rebuilt.
    """
    with _LOCK:
        per = spline.__dict__.setdefault("_integrators", {})
        obj = per.get(key)
        if obj is None or obj.dyn is not dyn:
            if len(per) > 8:
                per.clear()
            obj = per[key] = make()
    return obj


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


__all__ = ["NativeIntegrators", "native_integrators", "run_native", "NX", "compiled_function",
           "compile_enabled", "cache_dir"]
