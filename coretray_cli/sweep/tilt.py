"""Each design's tilt input and its simulate-tray run.

Three kinds of tilt (:class:`~coretray_cli.sweep.spec.TiltEntry`):

* ``pump``: phi(t) = offset + A sin(2 pi f t + phase) with f = ratio omega_0 / (2 pi),
  omega_0 the small-oscillation frequency of *this* tray at phi = offset
  (docs/model.md, tray: omega_0^2 = g |sin phi| / (R (1 + K^2 sec^2 alpha(0) / R_B^2))).
  The ball is pumped parametrically, so the same entry pumps every tray of a sweep;
  the analytic tilt is passed to the integrator as it is (no smoothing).
* ``profile``: a ``configs/tilt`` synth profile (its tilt, ball start and release time),
  fixed in absolute time;
* ``log``: a recorded hall log CSV or ``track`` artifact, smoothed as by
  ``coretray simulate-tray``: it pumps only the tray it was recorded on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from coretray_cli.errors import InputError


@dataclass
class DesignRun:
    """A design's simulated ball and how its tilt was made (SI units)."""

    result: Any                      # TraySimResult
    attrs: dict                      # artifact attributes
    inputs: list = field(default_factory=list)
    omega0: float = float("nan")     # rad/s, small-oscillation frequency at the mean tilt
    pump_frequency: float = float("nan")   # Hz


def small_oscillation_omega(cfg: Any, phi: float) -> float:
    """omega_0 (rad/s) of the tray ``cfg`` about theta = 0 at constant tilt ``phi`` < 0 (rad)."""
    from coretray_cli.tray.dynamics import tray_dynamics

    return tray_dynamics(cfg).small_oscillation_omega(phi)


def pump_tilt(cfg: Any, pump: dict) -> tuple[Any, float, float]:
    """The pump's tilt for tray ``cfg``: ``(tilt, omega_0 rad/s, f Hz)``."""
    from coretray_cli.config.tilt_profile import SinusoidTilt

    omega0 = small_oscillation_omega(cfg, math.radians(pump["offset_deg"]))
    f = pump["ratio"] * omega0 / (2.0 * math.pi)
    if not 0.0 < f <= 20.0:
        raise InputError(f"the pump frequency {f:.4g} Hz (ratio {pump['ratio']:g} x omega_0 = "
                         f"{omega0:.4g} rad/s) is outside (0, 20] Hz", field="tilt.pump.ratio")
    tilt = SinusoidTilt(kind="sinusoid", offset_deg=pump["offset_deg"],
                        amplitude_deg=pump["amplitude_deg"], frequency=f,
                        phase_deg=pump["phase_deg"], ramp=pump["ramp"])
    return tilt, omega0, f


def _times(t0: float, t1: float, rate: float) -> np.ndarray:
    n = int(math.floor((t1 - t0) * rate + 1e-9)) + 1
    return t0 + np.arange(n) / rate


def _mean_omega(cfg: Any, phi: np.ndarray) -> float:
    mean = float(np.mean(phi))
    return small_oscillation_omega(cfg, mean) if mean < 0 else float("nan")


def _attrs(res: Any, theta0: float, theta0_source: str, thetadot0: float, tilt: str) -> dict:
    kinds = [e.kind for e in res.events]
    return {"theta0": theta0, "theta0_source": theta0_source, "thetadot0": thetadot0,
            "c": res.c, "c_source": "tray config damping.c", "tilt": tilt,
            "n_bounces": kinds.count("bounce"), "n_rests": kinds.count("rest"),
            "integrator": res.stats.get("method", ""), "rtol": res.stats.get("rtol", float("nan")),
            "atol": res.stats.get("atol", float("nan"))}


def simulate_design(cfg: Any, tilt: dict, sim: dict) -> DesignRun:
    """Simulate the ball of tray ``cfg`` under the design's ``tilt`` (a resolved
    :class:`~coretray_cli.sweep.spec.TiltChoice` spec) with the ``sim`` settings
    (:class:`~coretray_cli.sweep.spec.SimulateSettings` as a mapping)."""
    from coretray_cli.tray.simulate import simulate_tray

    kind = tilt["kind"]
    theta0_deg = tilt.get("theta0_deg")
    if theta0_deg is None:
        theta0_deg = sim.get("theta0_deg")
    duration, rate, thetadot0 = float(sim["duration"]), float(sim["rate"]), float(sim["thetadot0"])
    if kind == "pump":
        signal, omega0, f = pump_tilt(cfg, tilt["pump"])
        theta0 = math.radians(theta0_deg)
        res = simulate_tray(cfg, signal, _times(0.0, duration, rate), theta0, thetadot0,
                            cfg.damping.c, method=sim["method"])
        p = tilt["pump"]
        text = (f"pump: phi = {p['offset_deg']:g} deg + {p['amplitude_deg']:g} deg sin(2 pi "
                f"{f:.6g} Hz t + {p['phase_deg']:g} deg), {p['ratio']:g} x omega_0 = "
                f"{omega0:.6g} rad/s")
        attrs = _attrs(res, theta0, "sweep theta0_deg", thetadot0, text)
        attrs.update(omega0=omega0, pump_frequency=f)
        return DesignRun(res, attrs, [], omega0, f)
    path = Path(tilt["path"])
    if kind == "profile":
        from coretray_cli.config.tilt_profile import CsvTilt, load_tilt_profile
        from coretray_cli.tray.tilt import read_tilt_log

        profile = load_tilt_profile(path)
        inputs = [path]
        signal, t_end = profile.tilt, duration
        if isinstance(profile.tilt, CsvTilt):
            csv = Path(profile.tilt.path)
            csv = csv if csv.is_absolute() else path.parent / csv
            signal = read_tilt_log(csv, cfg).smooth(float(sim["tilt_cutoff_hz"]))
            t_end = min(t_end, signal.t_end)
            inputs.append(csv)
        t0 = profile.release_time or 0.0
        if not t_end > t0:
            raise InputError(f"nothing to simulate: the ball is released at {t0:g} s, the run "
                             f"ends at {t_end:g} s", file=path, field="release_time")
        theta0 = math.radians(theta0_deg) if tilt.get("theta0_deg") is not None else profile.theta0
        thetadot0 = profile.thetadot0 if profile.release_time is None else 0.0
        res = simulate_tray(cfg, signal, _times(t0, t_end, rate), theta0, thetadot0,
                            cfg.damping.c, method=sim["method"])
        attrs = _attrs(res, theta0, f"profile {path.name}", thetadot0, f"profile {path}")
        return DesignRun(res, attrs, inputs, _mean_omega(cfg, res.phi))
    if kind == "log":
        from coretray_cli.tray.stage import run_simulate_tray
        from coretray_cli.tray.tilt import read_tilt_log

        log = read_tilt_log(path, cfg)
        theta0 = None if theta0_deg is None else math.radians(theta0_deg)
        t_end = min(float(log.t[0]) + duration, float(log.t[-1]))
        run = run_simulate_tray(cfg, log, theta0=theta0, thetadot0=thetadot0, t_end=t_end,
                                rate=rate, cutoff_hz=float(sim["tilt_cutoff_hz"]),
                                method=sim["method"])
        attrs = run.attrs()
        attrs["tilt"] = f"log {path}"
        return DesignRun(run.result, attrs, [path], _mean_omega(cfg, run.result.phi))
    raise InputError(f"unknown tilt kind {kind!r}", field="tilt")
