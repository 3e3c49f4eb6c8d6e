"""Reading the artifacts a figure is made from, and naming them in titles.

Every figure accepts either a path or an already loaded
:class:`~coretray_cli.io.artifacts.Artifact`; a path is read with the stage
and datasets the figure needs, so a wrong-stage or incomplete artifact is an
:class:`~coretray_cli.errors.InputError` naming the file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable

import numpy as np

from coretray_cli.errors import InputError
from coretray_cli.io.artifacts import Artifact, read_artifact

def load(source: Any, stage: str | Iterable[str], required: Iterable[str] = ()) -> Artifact:
    """Return ``source`` as an Artifact of ``stage`` holding ``required`` datasets."""
    stages = {stage} if isinstance(stage, str) else set(stage)
    if isinstance(source, Artifact):
        if source.stage not in stages:
            want = " or ".join(sorted(stages))
            raise InputError(f"this is a '{source.stage}' artifact; expected {want}",
                             file=source.path, field="stage")
        for name in required:
            if name not in source:
                raise InputError("required dataset is missing", file=source.path, field=name)
        return source
    return read_artifact(source, stages, required=required)


def find_key(config: Any, *keys: str) -> Any:
    """The first value stored under any of ``keys`` in a nested config (breadth first).

    Artifacts record their resolved config either as one model (e.g. a tray
    config) or as a mapping of several (``{"tray": ..., "biped": ...}``); this
    finds a key in either layout. Returns ``None`` when absent.
    """
    queue = [config]
    while queue:
        node = queue.pop(0)
        if isinstance(node, dict):
            for key in keys:
                if key in node and not isinstance(node[key], dict):
                    return node[key]
            queue.extend(v for v in node.values() if isinstance(v, (dict, list)))
        elif isinstance(node, list):
            queue.extend(v for v in node if isinstance(v, (dict, list)))
    return None


def short_path(path: str | Path, parts: int = 3) -> str:
    """The last ``parts`` components of a path (enough to say which run it is)."""
    p = Path(path)
    return "/".join(p.parts[-parts:]) if len(p.parts) > parts else str(p)


def run_name(art: Artifact) -> str:
    """The experiment the artifact ``art`` belongs to: its folder, skipping an ``out/`` level."""
    parent = Path(art.path).resolve().parent
    if parent.name in ("out", "outputs", "artifacts") and parent.parent.name:
        parent = parent.parent
    return parent.name or Path(art.path).stem


def tray_name(art: Artifact) -> str:
    """The tray design's ``name`` from the config recorded in ``art``, else the file's stem."""
    config = art.config
    name = None
    if isinstance(config, dict):
        tray = config.get("tray")
        if isinstance(tray, dict) and isinstance(tray.get("name"), str):
            name = tray["name"]
        elif isinstance(config.get("name"), str):
            name = config["name"]
    if name is None:
        found = find_key(config, "name")
        name = found if isinstance(found, str) else None
    return name or Path(art.path).stem


def _tray_config(art: Artifact) -> dict:
    config = art.config
    if isinstance(config, dict) and isinstance(config.get("tray"), dict) \
            and isinstance(config["tray"].get("tray"), dict):
        return config["tray"]                     # {"tray": TrayConfig, ...}
    return config if isinstance(config, dict) else {}


def tray_design(art: Artifact) -> str:
    """A short description of the tray design recorded in ``art``: path radius R and rail
    angle alpha(theta)."""
    cfg = _tray_config(art)
    shape = cfg.get("tray") if isinstance(cfg.get("tray"), dict) else {}
    parts = []
    if isinstance(shape.get("R"), (int, float)):
        parts.append(f"R = {shape['R']:.2f} m")
    alpha = shape.get("alpha") if isinstance(shape.get("alpha"), dict) else {}
    if isinstance(alpha.get("value_deg"), (int, float)):
        parts.append(f"$\\alpha$ = {alpha['value_deg']:g} deg")
    elif isinstance(alpha.get("coefficients"), list):
        terms = []
        for k, a in enumerate(alpha["coefficients"]):
            if abs(a) > 1e-12:
                deg = np.rad2deg(a)
                terms.append(f"{deg:.3g}" + ("" if k == 0 else " cos $\\theta$" if k == 1
                                               else f" cos {k}$\\theta$"))
        parts.append("$\\alpha$ = " + (" + ".join(terms) if terms else "0") + " deg")
    elif alpha.get("table") is not None:
        parts.append("$\\alpha(\\theta)$ from a table")
    elif isinstance(alpha.get("formula"), str):
        parts.append(f"$\\alpha$ = {alpha['formula']} rad")
    return ", ".join(parts)


def damping_c(art: Artifact) -> float | None:
    """The rolling-resistance coefficient c (N m s/rad) the simulation ``art`` used, if
    recorded."""
    for key in ("c", "damping_c"):
        value = art.attrs.get(key)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
    config = art.config
    if isinstance(config, dict):
        damping = config.get("damping")
        if not isinstance(damping, dict) and isinstance(config.get("tray"), dict):
            damping = config["tray"].get("damping")
        if isinstance(damping, dict) and isinstance(damping.get("c"), (int, float)):
            return float(damping["c"])
    return None


def finite_time(art: Artifact, name: str = "time") -> np.ndarray:
    """The dataset ``name`` of ``art`` as a strictly increasing, finite time vector (s), or
    an InputError naming it."""
    t = np.asarray(art[name], dtype=float).ravel()
    if t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise InputError("time must be finite and strictly increasing with >= 2 samples",
                         file=art.path, field=name)
    return t


def column(art: Artifact, name: str, n: int, index: int | None = None) -> np.ndarray:
    """Dataset ``name`` of ``art`` (optionally its column ``index``) checked to have ``n`` rows."""
    a = np.asarray(art[name], dtype=float)
    if index is not None:
        if a.ndim != 2 or a.shape[1] <= index:
            raise InputError(f"expected an (N, >{index}) array, got shape {a.shape}",
                             file=art.path, field=name)
        a = a[:, index]
    if a.shape[0] != n:
        raise InputError(f"has {a.shape[0]} rows but time has {n}", file=art.path, field=name)
    return a
