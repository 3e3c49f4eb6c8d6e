"""The `simulate-tray` stage as a library call: tilt log in, trajectory artifact out.

:func:`run_simulate_tray` resolves the inputs the command line gives (initial
angle, rolling resistance, output times) from a tilt log, runs
:func:`~coretray_cli.tray.simulate.simulate_tray` and returns the result;
:class:`SimulateTrayRun` lays it out as the ``simulate-tray`` artifact (its
``datasets()``, ``attrs()`` and ``group_attrs()``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import numpy as np

from coretray_cli.errors import InputError
from coretray_cli.io.artifacts import Dataset, read_artifact
from coretray_cli.tray.initial import InitialState, estimate_initial_state
from coretray_cli.tray.simulate import TraySimResult, check_tolerance, engines_of, simulate_tray
from coretray_cli.tray.tilt import DEFAULT_CUTOFF_HZ, TiltLog

#: A log sample this close (s) to the simulated interval's ends is inside it.
SAMPLE_SLACK = 1e-12
#: t_start and t_end may lie this far (s) outside the log: the rounding of a typed time.
SPAN_SLACK = 1e-9
#: Added to (t_end - t_start) * rate before rounding down the sample count: a whole
#: number of samples computed as 99.99999999 still counts as 100.
COUNT_SLACK = 1e-9


@dataclass
class SimulateTrayRun:
    """A finished simulate-tray run: the result and how its inputs were resolved."""

    result: TraySimResult
    theta0: float
    theta0_source: str
    thetadot0: float
    c: float
    c_source: str
    cutoff_hz: float
    restitution: float = 0.0

    def datasets(self) -> dict[str, Dataset]:
        """The ``simulate-tray`` artifact's datasets (SI units)."""
        res = self.result
        out = {
            "time": Dataset(res.time, "s", "output times"),
            "theta": Dataset(res.theta, "rad", "ball angle on the path (0 = farthest from the axis)"),
            "theta_dot": Dataset(res.theta_dot, "rad/s"),
            "phi": Dataset(res.phi, "rad", "tray tilt about the world x axis (smoothed hall log)"),
            "phi_dot": Dataset(res.phi_dot, "rad/s"),
            "phi_ddot": Dataset(res.phi_ddot, "rad/s^2"),
        }
        if res.theta_ddot is not None:
            out["theta_ddot"] = Dataset(res.theta_ddot, "rad/s^2")
            out["tilt_torque"] = Dataset(res.tilt_torque, "N m",
                                         "torque the tilt motor applies to the tray (phi equation)")
            out["ball_position"] = Dataset(res.ball_position, "m",
                                           "ball centre in the world frame (x forward, y, z up), N x 3")
        ev = res.event_arrays()
        out.update({
            "events/time": Dataset(ev["time"], "s"),
            "events/theta": Dataset(ev["theta"], "rad"),
            "events/kind": Dataset(ev["kind"], "text", "bounce, rest or leave"),
            "events/end": Dataset(ev["end"], "text", "lower or upper tray end"),
            "events/theta_dot_before": Dataset(ev["theta_dot_before"], "rad/s"),
            "events/theta_dot_after": Dataset(ev["theta_dot_after"], "rad/s"),
        })
        return out

    def attrs(self) -> dict:
        """File attributes of the artifact (SI units; angles in rad)."""
        n = {k: sum(e.kind == k for e in self.result.events) for k in ("bounce", "rest", "leave")}
        return {"theta0": self.theta0, "theta0_source": self.theta0_source,
                "thetadot0": self.thetadot0, "c": self.c, "c_source": self.c_source,
                "tilt_cutoff_hz": self.cutoff_hz, "n_bounces": n["bounce"],
                "n_rests": n["rest"], "integrator": self.result.stats["method"],
                "rtol": self.result.stats["rtol"], "atol": self.result.stats["atol"]}

    def group_attrs(self) -> dict:
        """Attributes of the ``events`` group: the coefficient of restitution (1)."""
        return {"events": {"restitution": self.restitution}}


def damping_from_artifact(path: str | Path) -> float:
    """c (N m s/rad) from the ``fit-damping`` artifact at ``path`` (its scalar dataset ``c``)."""
    art = read_artifact(path, "fit-damping", required=["c"])
    value = np.asarray(art["c"], dtype=float)
    if value.size != 1 or not math.isfinite(float(value.ravel()[0])) or float(value.ravel()[0]) < 0:
        raise InputError("c must be one finite value >= 0 N m s/rad", file=path, field="c")
    return float(value.ravel()[0])


def output_times(log: TiltLog, t_start: float, t_end: float,
                 rate: Optional[float]) -> np.ndarray:
    """Output times (s): the log's own sample times in [t_start, t_end], or a uniform
    grid at ``rate`` (Hz)."""
    if rate is None:
        sel = log.t[(log.t >= t_start - SAMPLE_SLACK) & (log.t <= t_end + SAMPLE_SLACK)]
        return np.r_[t_start, sel[sel > t_start + SAMPLE_SLACK]]
    if not (math.isfinite(rate) and rate > 0):
        raise InputError("must be > 0 Hz", field="--rate")
    n = int(math.floor((t_end - t_start) * rate + COUNT_SLACK)) + 1
    return t_start + np.arange(n) / rate


def run_simulate_tray(cfg: Any, log: TiltLog, *, theta0: Optional[float] = None,
                      thetadot0: float = 0.0, c: Optional[float] = None,
                      damping: Optional[str | Path] = None, t_start: Optional[float] = None,
                      t_end: Optional[float] = None, rate: Optional[float] = None,
                      cutoff_hz: float = DEFAULT_CUTOFF_HZ, rtol: Optional[float] = None,
                      atol: Optional[float] = None, method: str = "auto",
                      initial: Optional[str | Path] = None) -> SimulateTrayRun:
    """Simulate the ball under a recorded tilt; the options are checked first (InputError
    naming the command-line option).

    Parameters
    ----------
    cfg : tray config.
    log : the tilt log (:func:`~coretray_cli.tray.tilt.read_tilt_log`).
    theta0 : initial angle (rad); default the first found theta of a ``track``
        log (the simulation then starts at that frame).
    thetadot0 : initial rate (rad/s).
    c : rolling resistance (N m s/rad); default the config's ``damping.c``.
    damping : a ``fit-damping`` artifact giving c (not with ``c``).
    t_start : start of the simulated interval (s); default the start of the log.
    t_end : end of the simulated interval (s); default the end of the log.
    rate : output rate (Hz); default the log's own sample times.
    cutoff_hz : tilt smoothing cutoff (Hz), see :class:`~coretray_cli.tray.tilt.SmoothTilt`.
    rtol : integrator relative tolerance (1); default :func:`simulate_tray`'s.
    atol : integrator absolute tolerance (rad, rad/s); default :func:`simulate_tray`'s.
    method : integration method, a key of :data:`~coretray_cli.tray.simulate.METHODS`.
    initial : a ``track`` artifact; the simulation starts at its first found frame
        from theta0, thetadot0 fitted through the model to its first second
        (:func:`~coretray_cli.tray.initial.estimate_initial_state`). Excludes
        ``theta0`` and a nonzero ``thetadot0``.
    """
    engines_of(method, "--method")
    if not (math.isfinite(cutoff_hz) and cutoff_hz > 0):
        raise InputError("must be > 0 Hz", field="--tilt-cutoff-hz")
    kw = {name: check_tolerance(value, f"--{name}")
          for name, value in (("rtol", rtol), ("atol", atol)) if value is not None}
    c, c_source = _resistance(cfg, c, damping)
    tilt = log.smooth(cutoff_hz)
    start = _start(cfg, log, tilt, theta0, thetadot0, initial, c)
    t_lo, t_hi = float(log.t[0]), float(log.t[-1])
    t_start = start.t0 if t_start is None and start.t0 is not None else t_start
    t_start = t_lo if t_start is None else float(t_start)
    t_end = t_hi if t_end is None else float(t_end)
    if not (t_lo - SPAN_SLACK <= t_start < t_end <= t_hi + SPAN_SLACK):
        raise InputError(f"need {t_lo:.6g} <= t_start < t_end <= {t_hi:.6g} s (the log's span); "
                         f"got [{t_start:.6g}, {t_end:.6g}]", file=log.path,
                         field="--t-start/--t-end")
    t_eval = output_times(log, t_start, t_end, rate)
    if t_eval.size < 2:
        raise InputError("fewer than 2 output times in the interval", file=log.path,
                         field="--rate")
    result = simulate_tray(cfg, tilt, t_eval, start.theta0, start.thetadot0, c, method=method,
                           **kw)
    return SimulateTrayRun(result=result, theta0=start.theta0, theta0_source=start.source,
                           thetadot0=start.thetadot0, c=c, c_source=c_source,
                           cutoff_hz=cutoff_hz, restitution=float(cfg.tray.restitution))


@dataclass(frozen=True)
class _Start:
    """The initial state theta0 (rad), thetadot0 (rad/s), where it came from, and the
    time the run starts at (s; None: the start of the log or ``t_start``)."""

    theta0: float
    thetadot0: float
    source: str
    t0: Optional[float] = None


def _resistance(cfg: Any, c: Optional[float], damping: Optional[str | Path]) -> tuple[float, str]:
    """c (N m s/rad) and where it came from: --c, a fit-damping artifact or the config."""
    if c is not None and damping is not None:
        raise InputError("give either --c or --damping, not both", field="--c/--damping")
    if c is not None:
        if not (math.isfinite(c) and c >= 0):
            raise InputError("must be >= 0 N m s/rad", field="--c")
        return float(c), "--c"
    if damping is not None:
        return damping_from_artifact(damping), str(damping)
    return float(cfg.damping.c), "tray config damping.c"


def _start(cfg: Any, log: TiltLog, tilt: Any, theta0: Optional[float], thetadot0: float,
           initial: Optional[str | Path], c: float) -> _Start:
    """The initial state: fitted to a track (--initial), given (--theta0-deg,
    --thetadot0), or the first found theta of a track used as the tilt log."""
    if initial is not None:
        if theta0 is not None or thetadot0 != 0.0:
            raise InputError("give either --initial or --theta0-deg/--thetadot0, not both",
                             field="--initial")
        state = initial_from_track(cfg, tilt, initial, c)
        t_lo, t_hi = float(log.t[0]), float(log.t[-1])
        if not t_lo <= state.t0 < t_hi:
            raise InputError(f"the track starts at {state.t0:.6g} s, outside the tilt log's "
                             f"span [{t_lo:.6g}, {t_hi:.6g}] s", file=initial, field="time")
        return _Start(state.theta0, state.thetadot0,
                      f"fitted to the first {state.samples} found frames of {initial} "
                      f"(model residual {math.degrees(state.residual_rms):.3f} deg RMS)", state.t0)
    if theta0 is None:
        first = log.first_theta
        if first is None:
            raise InputError("this tilt log has no theta to start from; give --theta0-deg",
                             file=log.path, field="--theta0-deg")
        k = int(np.flatnonzero(np.isfinite(log.theta))[0])
        start = _Start(first, thetadot0, f"first found theta of {log.source}", float(log.t[k]))
    else:
        start = _Start(theta0, thetadot0, "--theta0-deg")
    lo, hi = cfg.tray.theta_limits
    if not lo <= start.theta0 <= hi:
        raise InputError(f"theta0 = {math.degrees(start.theta0):.6g} deg is outside the tray's "
                         f"limits {list(cfg.tray.theta_limits_deg)} deg", field="--theta0-deg")
    if not math.isfinite(thetadot0):
        raise InputError("must be finite", field="--thetadot0")
    return start


def initial_from_track(cfg: Any, tilt: Any, path: str | Path, c: float) -> InitialState:
    """Initial state (t0 s, theta0 rad, thetadot0 rad/s) fitted to the ``track`` artifact at
    ``path`` through the model of ``cfg`` under ``tilt`` with rolling resistance c (N m s/rad)."""
    art = read_artifact(path, "track", required=["time", "theta"])
    found = art["found"] if "found" in art else None
    return estimate_initial_state(cfg, tilt, art["time"], art["theta"], found, c=c,
                                  source=str(path))
