"""One design's whole chain: tray config -> tilt -> simulate-tray -> fit-ps -> solve-gait
(the decoupled chain), or tray config -> the coupled walker's solve-gait --tray (the
coupled chain).

:func:`run_design` is the body of one sweep task. It takes and returns plain data
(numbers, text and file paths: nothing else crosses the wire), writes the design's stage
artifacts into its folder ``designs/<key>/`` (each with the usual provenance) and, last,
``result.json``, whose presence marks the task as finished:

* ``tray.yaml``: the design's tray config (a valid config for every stage);
* ``design.yaml``: the task as it was given (axis values, settings, versions, key);
* ``sim.h5`` (``simulate-tray``), ``ps.h5`` (``fit-ps``), ``gait.h5`` (``solve-gait``);
  the coupled chain writes only ``gait.h5`` (``solve-gait --tray``: the coupled gaits,
  the tilt motor against its limits, the elastic answers).

A design whose chain stops (a ball that never completes a round trip has no PS; a PS
outside the walker's rail; ...) is a *failed* design: its record carries the stage and
the reason, and the sweep goes on.
"""

from __future__ import annotations

import json
import math
import os
import socket
import time
from pathlib import Path
from typing import Any

import numpy as np

from coretray_cli.errors import CoretrayError, NoSolutionError
from coretray_cli.io.atomic import write_text_atomic

#: Name of the file that marks a finished design.
RESULT_NAME = "result.json"
#: Columns each design contributes to its rows: units, description.
DESIGN_COLUMNS = {
    "omega0": ("rad/s", "small-oscillation frequency of the tray at the (mean) tilt"),
    "pump_frequency": ("Hz", "frequency of a pump tilt (NaN for profiles and logs)"),
    "theta_min": ("rad", "smallest ball angle of the simulated run"),
    "theta_max": ("rad", "largest ball angle of the simulated run"),
    "n_bounces": ("1", "tray-end bounces in the simulated run"),
    "max_stop_speed": ("rad/s", "fastest arrival at a tray end"),
    "n_round_trips": ("1", "complete round trips of the ball found by fit-ps"),
    "cycle_duration": ("s", "duration of the fitted round trip"),
    "ps_min": ("m", "smallest PS(s)"),
    "ps_max": ("m", "largest PS(s)"),
    "ps_r_squared": ("1", "R^2 of the PS fit"),
    "ps_rms_residual": ("m", "RMS residual of the PS fit"),
    "travel_fraction": ("1", "theta span of the fitted round trip over the tray's theta range"),
}


def _nan_design() -> dict:
    return {k: float("nan") for k in DESIGN_COLUMNS}


def _clean_stale(folder: Path) -> None:
    """Remove temporary files a killed worker left behind (``.<name>.<random>.tmp``)."""
    for p in folder.glob(".*.tmp"):
        try:
            p.unlink()
        except OSError:
            pass


def _simulate(cfg: Any, task: dict, folder: Path, command: str, design: dict):
    from coretray_cli.io.artifacts import write_artifact
    from coretray_cli.sweep.tilt import simulate_design
    from coretray_cli.tray.stage import SimulateTrayRun

    run = simulate_design(cfg, task["tilt"], task["simulate"])
    res = run.result
    stage = SimulateTrayRun(result=res, theta0=run.attrs["theta0"],
                            theta0_source=run.attrs["theta0_source"],
                            thetadot0=run.attrs["thetadot0"], c=res.c,
                            c_source=run.attrs["c_source"],
                            cutoff_hz=run.attrs.get("tilt_cutoff_hz", float("nan")),
                            restitution=cfg.tray.restitution)
    path = folder / "sim.h5"
    write_artifact(path, "simulate-tray", stage.datasets(), attrs={**stage.attrs(), **run.attrs},
                   group_attrs=stage.group_attrs(), config={"tray": cfg},
                   inputs=[folder / "tray.yaml", *run.inputs], command=command)
    stops = [abs(e.theta_dot_before) for e in res.events if e.kind == "bounce"]
    design.update(omega0=run.omega0, pump_frequency=run.pump_frequency,
                  theta_min=float(np.min(res.theta)), theta_max=float(np.max(res.theta)),
                  n_bounces=len(stops), max_stop_speed=max(stops) if stops else 0.0)
    return path, res


def _fit_ps(cfg: Any, sim_path: Path, res: Any, task: dict, folder: Path, command: str,
            design: dict) -> Path:
    from coretray_cli.errors import InputError
    from coretray_cli.identify.ps import run_fit_ps
    from coretray_cli.io.artifacts import write_artifact

    opts = task["fit_ps"]
    lo, hi = (math.degrees(a) for a in cfg.tray.theta_limits)
    try:
        fit = run_fit_ps(sim_path, cycle=opts["cycle"], form=opts["form"], start=opts["start"])
    except InputError as exc:
        if "round trip" not in exc.reason:
            raise
        th = np.degrees(res.theta)
        raise NoSolutionError(
            f"no PS: the ball never completes a round trip under this tilt (theta stays in "
            f"[{th.min():.1f}, {th.max():.1f}] deg of the tray's [{lo:g}, {hi:g}] deg; "
            f"{exc.reason})") from None
    design.update(n_round_trips=len(fit.round_trips), cycle_duration=fit.cycle_duration,
                  ps_r_squared=fit.fit.r_squared, ps_rms_residual=fit.fit.rms_residual)
    s = np.linspace(0.0, 1.0, 2001)
    ps = fit.fit(s)
    design.update(ps_min=float(ps.min()), ps_max=float(ps.max()))
    sel = (res.time >= fit.cycle.start_time) & (res.time <= fit.cycle.end_time)
    span = float(np.ptp(res.theta[sel])) if sel.any() else 0.0
    design["travel_fraction"] = span / math.radians(hi - lo)
    path = folder / "ps.h5"
    write_artifact(path, "fit-ps", fit.datasets(), attrs=fit.attrs(), inputs=[sim_path],
                   command=command)
    need = float(opts["min_travel_fraction"])
    if design["travel_fraction"] < need:
        th = np.degrees(res.theta[sel])
        raise NoSolutionError(
            f"no end-to-end travel: the fitted round trip spans theta [{th.min():.1f}, "
            f"{th.max():.1f}] deg, {100 * design['travel_fraction']:.0f} % of the tray's "
            f"[{lo:g}, {hi:g}] deg (fit_ps.min_travel_fraction = {need:g})")
    return path


def run_chain(task: dict, folder: Path, design: dict, progress: dict) -> list[dict]:
    """The chain's stages in order for ``task`` (see :func:`run_design`), writing into
    ``folder`` and filling ``design`` with the design's numbers; ``progress['stage']``
    names the stage running.

    Returns the gait rows (see :data:`~coretray_cli.sweep.gaits.GAIT_COLUMNS`, or
    :func:`~coretray_cli.sweep.gaits.coupled_columns` for ``task['chain']`` coupled).
    """
    import yaml

    from coretray_cli.config.base import parse_config
    from coretray_cli.config.biped import BipedConfig
    from coretray_cli.config.tray import TrayConfig
    from coretray_cli.sweep.gaits import solve_gaits

    command = task["command"]
    progress["stage"] = "tray config"
    cfg = parse_config(task["tray"], TrayConfig, source=folder / "tray.yaml")
    biped = parse_config(task["biped"], BipedConfig, source="biped")
    write_text_atomic(folder / "tray.yaml", yaml.safe_dump(task["tray"], sort_keys=False))
    if task.get("chain", "decoupled") == "coupled":
        from coretray_cli.sweep.gaits import solve_coupled_gaits

        design.clear()                  # no simulate-tray or fit-ps numbers
        progress["stage"] = "solve-gait --tray"
        options = dict(task["gait"], pelvis=task["pelvis"], step_time=task["step_time"])
        return solve_coupled_gaits(cfg, biped, task["tl"], options, out=folder / "gait.h5",
                                   command=command, tray_path=folder / "tray.yaml")
    progress["stage"] = "simulate-tray"
    sim_path, res = _simulate(cfg, task, folder, command, design)
    progress["stage"] = "fit-ps"
    ps_path = _fit_ps(cfg, sim_path, res, task, folder, command, design)
    progress["stage"] = "solve-gait"
    options = dict(task["gait"], pelvis=task["pelvis"], step_time=task["step_time"])
    return solve_gaits(ps_path, biped, task["tl"], options, out=folder / "gait.h5",
                       command=command)


def run_design(task: dict) -> dict:
    """Run one design's chain (the body of a sweep task) and return its record.

    ``task`` holds plain data only: ``key``, ``folder`` (absolute path), ``command``,
    ``chain`` (decoupled | coupled), ``tray`` and ``biped`` (config mappings), ``tilt``
    (resolved tilt spec; None in the coupled chain), ``simulate``, ``fit_ps``, ``gait``
    (settings), ``pelvis``, ``step_time``, ``tl`` (m) and ``axis_values``. The record
    holds ``status`` ("ok" | "failed"), ``failure`` ("design": the chain stopped for a
    reason of the design, "unexpected": anything else), ``stage``, ``error``, the
    ``design`` numbers (:data:`DESIGN_COLUMNS`; none in the coupled chain), the
    ``gait`` rows, ``task_time_s`` (wall) and ``task_cpu_s`` (CPU time of the whole
    process meanwhile, its other threads included) and the ``worker``. It is also written to
    ``result.json`` in the design's folder.
    """
    import yaml

    t0, c0 = time.perf_counter(), time.process_time()
    folder = Path(task["folder"])
    folder.mkdir(parents=True, exist_ok=True)
    _clean_stale(folder)
    write_text_atomic(folder / "design.yaml", yaml.safe_dump(task, sort_keys=False))
    design = _nan_design()
    progress = {"stage": "start"}
    record = {"key": task["key"], "status": "ok", "failure": "", "stage": "", "error": "",
              "gait": []}
    try:
        from coretray_cli import __version__

        wanted = task.get("versions", {}).get("coretray", __version__)
        if wanted != __version__:
            raise RuntimeError(f"this worker runs coretray {__version__}, the sweep was keyed for "
                               f"{wanted}: install the same coretray on every worker")
        record["gait"] = run_chain(task, folder, design, progress)
    except CoretrayError as exc:
        record.update(status="failed", failure="design", stage=progress["stage"],
                      error=exc.message)
    except Exception as exc:  # noqa: BLE001 - a design's failure must not stop the sweep
        record.update(status="failed", failure="unexpected", stage=progress["stage"],
                      error=f"{type(exc).__name__}: {exc}")
    record["design"] = design
    record["task_time_s"] = time.perf_counter() - t0
    record["task_cpu_s"] = time.process_time() - c0
    record["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    write_text_atomic(folder / RESULT_NAME, json.dumps(record, indent=1, allow_nan=True))
    return record


def read_record(folder: Path, key: str) -> dict | None:
    """The finished record in ``folder`` if it is there, readable and for ``key``."""
    path = folder / RESULT_NAME
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get("key") != key:
        return None
    return record
