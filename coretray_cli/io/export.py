"""Export an artifact for tools that do not read coretray's HDF5 layout directly.

* CSV (pandas, spreadsheets): one table per group and row count, column
  headers carry the units (``theta [rad]``); scalars, odd-sized arrays and
  every attribute (provenance included) go to ``metadata.json``.
* MAT (MATLAB ``load``): groups become structs, attributes a struct ``attrs``; the
  file's descriptive header gives the time as ``created`` does (``$SOURCE_DATE_EPOCH``
  if set), so the same artifact exported twice then gives the same bytes.

MATLAB can also read any artifact as is with ``h5read``/``h5readatt``.
"""

from __future__ import annotations

import csv
import json
import os
import re
from collections import defaultdict
from pathlib import Path

import numpy as np

from coretray_cli.errors import InputError
from coretray_cli.io.artifacts import Artifact, created_stamp, read_artifact

#: Column labels of the multi-column datasets the stages write.
_LABELS = {
    "pixel": ("u", "v"),
    "ball_position": ("x", "y", "z"),
    "grf": ("F_T", "F_N"),
    "u": ("u1", "u2"),
    "x": ("q_st", "q_sw", "d_t", "qd_st", "qd_sw", "qd_t"),
}


def _columns(name: str, arr: np.ndarray) -> list[tuple[str, np.ndarray]]:
    base = name.rsplit("/", 1)[-1]
    if arr.ndim == 1:
        return [(base, arr)]
    flat = arr.reshape(arr.shape[0], -1)
    labels = _LABELS.get(base)
    if labels is None or len(labels) != flat.shape[1]:
        labels = tuple(str(j) for j in range(flat.shape[1]))
    return [(f"{base}_{lab}", flat[:, j]) for j, lab in enumerate(labels)]


def _table_key(name: str, arr: np.ndarray) -> tuple[str, int] | None:
    if arr.ndim == 0 or arr.shape[0] < 2:
        return None
    group = name.rsplit("/", 1)[0] if "/" in name else ""
    return group, int(arr.shape[0])


def _safe(name: str) -> str:
    return re.sub(r"[^0-9A-Za-z_]", "_", name).strip("_") or "root"


def _json_value(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.generic,)):
        return v.item()
    return v


def export_csv(art: Artifact, out_dir: str | Path) -> list[Path]:
    """Write ``art`` as CSV tables plus ``metadata.json`` into ``out_dir``; return the files."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    tables: dict[tuple[str, int], list[str]] = defaultdict(list)
    loose: dict[str, object] = {}
    for name, arr in art.data.items():
        arr = np.asarray(arr)
        key = _table_key(name, arr)
        if key is None:
            loose[name] = {"value": _json_value(arr), "units": art.units.get(name, "")}
        else:
            tables[key].append(name)
    lengths_per_group: dict[str, int] = defaultdict(int)
    for group, _n in tables:
        lengths_per_group[group] += 1
    written = []
    for (group, n), names in sorted(tables.items()):
        stem = _safe(group) if group else "data"
        if lengths_per_group[group] > 1:
            stem += f"_n{n}"
        path = out_dir / f"{stem}.csv"
        cols: list[tuple[str, np.ndarray]] = []
        for name in names:
            unit = art.units.get(name, "")
            for label, col in _columns(name, np.asarray(art.data[name])):
                cols.append((f"{label} [{unit}]" if unit and unit != "text" else label, col))
        with open(path, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow([c[0] for c in cols])
            for i in range(n):
                w.writerow([_cell(c[1][i]) for c in cols])
        written.append(path)
    meta = {"attrs": {k: _json_value(v) for k, v in art.attrs.items()},
            "group_attrs": {g: {k: _json_value(v) for k, v in a.items()}
                            for g, a in art.group_attrs.items() if a},
            "datasets": loose,
            "units": dict(art.units)}
    mpath = out_dir / "metadata.json"
    mpath.write_text(json.dumps(meta, indent=2, default=str), encoding="utf-8")
    written.append(mpath)
    return written


def _cell(v):
    if isinstance(v, (float, np.floating)):
        return "" if np.isnan(v) else repr(float(v))
    if isinstance(v, (np.bool_, bool)):
        return int(v)
    if isinstance(v, np.generic):
        return v.item()
    return v


def export_mat(art: Artifact, path: str | Path) -> Path:
    """Write ``art`` as a MATLAB ``.mat`` file (groups as structs); return its path."""
    from scipy.io import savemat

    root: dict = {}
    for name, arr in art.data.items():
        node = root
        parts = name.split("/")
        for part in parts[:-1]:
            node = node.setdefault(_safe(part), {})
        arr = np.asarray(arr)
        if arr.dtype == object:
            arr = np.asarray(arr.astype(str), dtype=object)
        node[_safe(parts[-1])] = arr
    units = {_safe(n): u for n, u in art.units.items()}
    attrs = {_safe(k): (str(v) if not isinstance(v, (int, float)) else v)
             for k, v in art.attrs.items()}
    root["units"] = units
    root["attrs"] = attrs
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    savemat(path, root, long_field_names=True, do_compression=True)
    _stamp_header(path)
    return path


def _stamp_header(path: Path) -> None:
    """Replace scipy's wall-clock time in the 116-byte text header of a MAT 5 file by
    :func:`~coretray_cli.io.artifacts.created_stamp`."""
    text = (f"MATLAB 5.0 MAT-file, Platform: {os.name}, Created on: {created_stamp()}, "
            "by coretray export").encode("ascii")
    with open(path, "r+b") as fh:
        fh.write(text[:116].ljust(116, b" "))


#: Export formats: CSV tables (pandas) or a MATLAB .mat file.
FORMATS = ("csv", "mat")


def export_artifact(path: str | Path, output: str | Path, fmt: str = "csv") -> list[Path]:
    """Export the artifact at ``path`` as CSV tables into the folder ``output`` or as the
    .mat file ``output`` (``fmt`` one of :data:`FORMATS`); return the files written."""
    if fmt not in FORMATS:
        raise InputError(f"must be {' or '.join(FORMATS)}", field="--format")
    art = read_artifact(path)
    return export_csv(art, output) if fmt == "csv" else [export_mat(art, output)]
