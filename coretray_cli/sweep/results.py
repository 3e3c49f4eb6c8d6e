"""A sweep's output folder: its manifest, the designs' records and the Parquet table.

Layout of ``results/``::

    sweep.json        which sweep the folder holds (name, spec hash, versions)
    sweep.yaml        the sweep spec as resolved (paths absolute, axes expanded)
    sweep.parquet     one row per (design, TL); units in each field's metadata
    designs/<key>/    each design's stage artifacts and result.json

The table is written atomically (a temporary file renamed over it). Each field carries
``units`` and ``description`` in its Arrow metadata; the table's metadata
``coretray.sweep`` holds the manifest and the counts. pandas reads it with
``pd.read_parquet``; :func:`read_table` returns the units too. The gait columns are the
chain's: those of solve-gait's summary (decoupled, with the design's simulate-tray and
fit-ps numbers) or of the coupled walker's (``chain: coupled``: the tilt motor's torque,
rate and power, the elastic answers).
"""

from __future__ import annotations

import datetime as _dt
import json
from pathlib import Path
from typing import Any, Iterable

from coretray_cli import __version__
from coretray_cli.errors import InputError
from coretray_cli.io.atomic import atomic_file, write_text_atomic
from coretray_cli.sweep.chain import DESIGN_COLUMNS
from coretray_cli.sweep.gaits import GAIT_COLUMNS, coupled_columns

MANIFEST_NAME = "sweep.json"
SPEC_NAME = "sweep.yaml"
TABLE_NAME = "sweep.parquet"
DESIGNS_DIR = "designs"
#: Columns about the run of each design (not results): units, description.
RUN_COLUMNS = {
    "design": ("text", "design key: its folder is designs/<design>"),
    "design_index": ("1", "position of the design in the sweep's order"),
    "status": ("text", "ok, or failed (the chain stopped; see stage and error)"),
    "failure": ("text", "design (a reason of the design) or unexpected; empty when ok"),
    "stage": ("text", "stage the chain stopped in"),
    "error": ("text", "why the chain stopped"),
}
#: Columns that describe how a run went, not what it computed (they differ between runs).
TIMING_COLUMNS = ("solve_time_s", "task_time_s", "task_cpu_s", "worker")
TAIL_COLUMNS = {
    "task_time_s": ("s", "wall time of the design's whole chain"),
    "task_cpu_s": ("s", "CPU time of the worker process during the chain"),
    "worker": ("text", "host:pid of the worker process that ran it"),
}
_BOOL = ("feasible", "strikes_valid", "swing_valid", "valid", "elastic_verified",
         "motor_within_limits", "answered")
_INT = ("n_intervals", "iterations", "design_index", "n_bounces", "n_round_trips")


def check_output(out: Path, name: str) -> dict | None:
    """Refuse an output folder ``out`` that is a file, holds another sweep than ``name``,
    or holds other files (InputError, exit 2). Returns the folder's manifest when it holds
    this sweep."""
    if out.exists() and not out.is_dir():
        raise InputError("exists and is not a folder", file=out)
    manifest_path = out / MANIFEST_NAME
    if manifest_path.is_file():
        try:
            manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InputError(f"unreadable sweep manifest ({exc.__class__.__name__})",
                             file=manifest_path) from None
        other = manifest.get("name") if isinstance(manifest, dict) else None
        if other != name:
            raise InputError(f"the folder holds the results of another sweep ({other!r}, not "
                             f"{name!r}); give another -o", file=out)
        return manifest
    if out.is_dir() and any(out.iterdir()):
        raise InputError("the folder is not empty and holds no sweep; give an empty or new "
                         "folder with -o", file=out)
    return None


def _write_atomic(path: Path, text: str) -> None:
    write_text_atomic(path, text)


def write_manifest(out: Path, sweep: Any, command: str) -> dict:
    """Write ``sweep.json`` and ``sweep.yaml`` of ``sweep`` into ``out`` (created if
    needed), with the ``command`` line."""
    import yaml

    out.mkdir(parents=True, exist_ok=True)
    (out / DESIGNS_DIR).mkdir(exist_ok=True)
    manifest = {"name": sweep.name, "spec_sha256": sweep.spec_sha256(),
                "sweep_file": str(Path(sweep.path).resolve()), "n_designs": sweep.n_designs,
                "tl": list(sweep.tls), "coretray_version": __version__, "command": command,
                "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}
    _write_atomic(out / MANIFEST_NAME, json.dumps(manifest, indent=1))
    resolved = {"spec": sweep.spec.model_dump(mode="json"), "base_tray": sweep.base_tray,
                "tilts": [{"label": t.label, **t.spec} for t in sweep.tilts],
                "axes": {a.key: {"values": a.values, "units": a.units} for a in sweep.tray_axes},
                "shared": sweep.shared}
    _write_atomic(out / SPEC_NAME, yaml.safe_dump(resolved, sort_keys=False))
    return manifest


def chain_columns(chain: str = "decoupled") -> tuple[dict, dict]:
    """The ``chain``'s (decoupled | coupled) design columns and gait columns (TL first):
    name -> (units, description) each."""
    if chain == "coupled":
        return {}, coupled_columns()
    return DESIGN_COLUMNS, GAIT_COLUMNS


def design_rows(design: Any, record: dict | None, tls: Iterable[float],
                chain: str = "decoupled") -> list[dict]:
    """The table rows of one ``design`` (one per TL of ``tls``, m) from its ``record``: its
    axis values, status, design numbers and gait results (the columns of the ``chain``);
    a failed or missing (None) design gets its reason and NaN results."""
    design_cols, gait_cols = chain_columns(chain)
    gait = {float(r["TL"]): r for r in (record or {}).get("gait", [])}
    base = {"design": design.folder_name, "design_index": design.index, **design.axis_values}
    if record is None:
        status = {"status": "failed", "failure": "unexpected", "stage": "", "error": "not run"}
        numbers, tail = {}, {}
    else:
        status = {k: record.get(k, "") for k in ("status", "failure", "stage", "error")}
        numbers = record.get("design", {})
        tail = {k: record.get(k) for k in TAIL_COLUMNS}
    rows = []
    for tl in tls:
        r = gait.get(float(tl), {})
        row = dict(base)
        row["TL"] = float(tl)
        row.update(status)
        row.update({k: numbers.get(k) for k in design_cols})
        row.update({k: r.get(k) for k in gait_cols if k != "TL"})
        row.update({k: tail.get(k) for k in TAIL_COLUMNS})
        rows.append(row)
    return rows


def _column(name: str, values: list, units: str):
    import pyarrow as pa

    if name in _BOOL:
        return pa.array([bool(v) if v is not None else False for v in values], pa.bool_())
    if name in _INT:
        return pa.array([None if v is None or v != v else int(v) for v in values], pa.int64())
    if units == "text" or any(isinstance(v, str) for v in values if v is not None):
        return pa.array(["" if v is None else (v if isinstance(v, str) else json.dumps(v))
                         for v in values], pa.string())
    return pa.array([float("nan") if v is None else float(v) for v in values], pa.float64())


def table_columns(axis_units: dict, chain: str = "decoupled") -> dict[str, tuple[str, str]]:
    """Every column of the table of a ``chain`` (decoupled | coupled) in order, the axes'
    from ``axis_units``: name -> (units, description)."""
    design_cols, gait_cols = chain_columns(chain)
    cols = {k: v for k, v in RUN_COLUMNS.items() if k in ("design", "design_index")}
    for key, units in axis_units.items():
        cols[key] = (units, f"swept axis {key}")
    cols["TL"] = gait_cols["TL"]
    cols.update({k: v for k, v in RUN_COLUMNS.items() if k not in cols})
    cols.update(design_cols)
    cols.update({k: v for k, v in gait_cols.items() if k != "TL"})
    cols.update(TAIL_COLUMNS)
    return cols


def build_table(rows: list[dict], axis_units: dict, meta: dict, chain: str = "decoupled"):
    """An Arrow table of ``rows`` with units and descriptions in the field metadata (the
    axes' units from ``axis_units``, the columns of the ``chain``) and ``meta`` as the
    table's ``coretray.sweep``."""
    import pyarrow as pa

    arrays, fields = [], []
    for name, (units, desc) in table_columns(axis_units, chain).items():
        col = _column(name, [r.get(name) for r in rows], units)
        arrays.append(col)
        fields.append(pa.field(name, col.type, metadata={"units": units, "description": desc}))
    schema = pa.schema(fields, metadata={"coretray.sweep": json.dumps(meta)})
    return pa.Table.from_arrays(arrays, schema=schema)


def write_table(path: Path, table: Any) -> Path:
    """Write the Arrow ``table`` to ``path`` (Parquet) atomically."""
    import pyarrow.parquet as pq

    with atomic_file(path) as tmp:
        pq.write_table(table, tmp)
    return path


def read_table(path: str | Path) -> tuple[Any, dict[str, str], dict]:
    """The sweep table at ``path`` (a results folder or its sweep.parquet) as
    ``(DataFrame, units per column, metadata)``; InputError when the file is missing or
    not a sweep table."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = Path(path)
    if path.is_dir():
        path = path / TABLE_NAME
    if not path.is_file():
        raise InputError("no sweep table here (run `coretray sweep` first)", file=path)
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        raise InputError(f"not a readable Parquet table ({exc.__class__.__name__})",
                         file=path) from None
    raw = (table.schema.metadata or {}).get(b"coretray.sweep")
    if raw is None:
        raise InputError("not a coretray sweep table (no coretray.sweep metadata)", file=path)
    units = {f.name: (f.metadata or {}).get(b"units", b"").decode() for f in table.schema}
    for need in ("design", "TL", "status"):
        if need not in units:
            raise InputError("column is missing", file=path, field=need)
    return table.to_pandas(), units, json.loads(raw)
