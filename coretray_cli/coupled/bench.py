"""From a coupled answer to the hardware: the designed tray's config, its tilt profile, the bench run.

* :func:`designed_tray` writes a tray design (R, alpha's cosine coefficients, the mount)
  into a copy of its template's config, validated like any tray config;
* :func:`tilt_profile` repeats a periodic step's ``phi(t)`` over several steps at the hall
  log's rate and :func:`tilt_csv_text` lays it out as a tilt log (``t``, ``phi``) that
  ``simulate-tray --tilt`` reads;
* :func:`bench_run` plays that profile on the fixed bench (``simulate-tray``'s model):
  the path the hardware would show before the tray is mounted on the walker. It differs
  from the path on the walker, which feels the hip's acceleration and the pelvis's pitch,
  and is shown beside it for comparison, not accepted against it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import yaml
from scipy.interpolate import CubicSpline

from coretray_cli.config.base import parse_config
from coretray_cli.config.tray import TrayConfig
from coretray_cli.coupled.model import TrayDesign

#: Sample rate (Hz) of a written tilt profile: the sample hall logs' rate.
TILT_RATE = 200.0
#: Smoothing cutoff (Hz) of the bench run: the written profile is exact (no hall
#: quantisation), so the cutoff only has to pass the step's harmonics.
BENCH_CUTOFF_HZ = 25.0


def designed_tray(template: TrayConfig, design: TrayDesign, *, name: str | None = None,
                  description: str | None = None) -> TrayConfig:
    """The ``template`` tray with the ``design``'s R (m), alpha cosine coefficients (rad) and mount (m),
    renamed ``name`` (default ``<template>-design``) with ``description`` (default the template's)."""
    data = template.model_dump(mode="json")
    data["name"] = name or f"{template.name}-design"
    if description is not None:
        data["description"] = description
    data["tray"]["R"] = float(design.R)
    if design.alpha:
        data["tray"]["alpha"] = {"coefficients": [float(a) for a in design.alpha]}
    data["mount_offset"] = float(design.mount)
    return parse_config(data, TrayConfig, source="designed tray")


def tray_yaml_text(cfg: TrayConfig, header: str = "") -> str:
    """The YAML text of the tray config ``cfg`` (keys in the config's order, unset options left out),
    after the comment lines of ``header``."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    body = yaml.safe_dump(cfg.model_dump(mode="json", exclude_none=True), sort_keys=False,
                          default_flow_style=False)
    return ("\n".join(lines) + "\n" if lines else "") + body


def tilt_profile(t: np.ndarray, phi: np.ndarray, t_f: float, steps: int = 4,
                 rate: float = TILT_RATE) -> tuple[np.ndarray, np.ndarray]:
    """``phi(t)`` (rad) of a periodic step over ``steps`` steps, sampled at ``rate`` (Hz).

    ``t`` (s), ``phi`` (rad) are the step's samples on ``[0, t_f]``; phi and its rate are
    continuous through the strike (the gearbox holds the tilt), so a periodic cubic spline
    through them repeats the step.
    """
    t, phi = np.asarray(t, float).ravel(), np.asarray(phi, float).ravel()
    keep = np.r_[True, np.diff(t) > 1e-12]
    t, phi = t[keep], phi[keep]
    y = phi.copy()
    y[-1] = y[0]                                   # periodic to round-off
    spline = CubicSpline(t, y, bc_type="periodic")
    n = int(math.floor(steps * t_f * rate + 1e-9)) + 1
    tt = np.arange(n) / rate
    return tt, spline(np.mod(tt, t_f))


def tilt_csv_text(t: np.ndarray, phi: np.ndarray, comment: str = "") -> str:
    """A tilt log for ``simulate-tray --tilt``: columns ``t`` (s) and ``phi`` (rad), after the comment
    lines of ``comment``."""
    head = [f"# {line}" for line in comment.splitlines() if line]
    rows = [f"{a:.6f},{b:.9f}" for a, b in zip(t, phi)]
    return "\n".join(head + ["t,phi"] + rows) + "\n"


def bench_run(cfg: TrayConfig, t: np.ndarray, phi: np.ndarray, theta0: float, thetadot0: float,
              *, cutoff_hz: float = BENCH_CUTOFF_HZ) -> Any:
    """``simulate-tray`` of the designed tray ``cfg`` driven by the tilt profile ``t`` (s), ``phi`` (rad),
    from the gait's ``theta0`` (rad) and ``thetadot0`` (rad/s), the profile smoothed at ``cutoff_hz``
    (Hz): a :class:`~coretray_cli.tray.stage.SimulateTrayRun`."""
    from coretray_cli.tray.stage import run_simulate_tray
    from coretray_cli.tray.tilt import TiltLog

    log = TiltLog(t=np.asarray(t, float), phi=np.asarray(phi, float), source="design tilt profile")
    lo, hi = cfg.tray.theta_limits          # a gait at a tray end may sit ~1e-8 rad past it (Ipopt's bound slack)
    return run_simulate_tray(cfg, log, theta0=float(np.clip(theta0, lo, hi)), thetadot0=float(thetadot0),
                             cutoff_hz=cutoff_hz)


