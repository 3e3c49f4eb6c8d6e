"""HDF5 artifacts: atomic writes, provenance, layout checks.

Every stage writes one HDF5 file through :func:`write_artifact` and reads its
inputs through :func:`read_artifact`. The layout is plain HDF5 so MATLAB
(``h5read``), pandas users (via h5py) and HDFView open it without coretray:

* numeric datasets, each with a ``units`` attribute (``"1"`` = dimensionless)
  and an optional ``description``; booleans are stored as ``uint8`` with the
  attribute ``boolean = 1``; text as UTF-8 strings;
* file attributes ``stage``, ``schema_version``, ``coretray_version``,
  ``created`` (ISO 8601, UTC; ``$SOURCE_DATE_EPOCH`` if set, so that a rerun can
  write the same bytes), ``command``, ``config`` (resolved YAML text),
  ``config_sha256``, ``inputs`` (JSON list of ``{"path", "sha256"}``) and
  ``software`` (JSON: the versions of Python and of the libraries that compute the
  numbers, and the CPU kernels asked for, see :mod:`coretray_cli.cpu_kernels`),
  plus stage-specific scalars;
* groups (names with ``/``) for nested results, with their own attributes.

Every stage's result follows one protocol, :class:`StageResult`: ``datasets()``
(name -> :class:`Dataset`) and ``attrs()`` (the stage's file attributes), and
optionally ``group_attrs()`` (group name -> attributes). :func:`write_artifact`
takes such a result in place of the datasets and writes every stage the same way.

A write goes to a temporary file in the target folder and is renamed over the
target only when complete, so an interrupted run never leaves a half-written
artifact and never destroys the previous one.
"""

from __future__ import annotations

import datetime as _dt
import functools
import hashlib
import json
import os
import platform
import shlex
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Protocol, runtime_checkable

import h5py
import numpy as np
import yaml
from pydantic import BaseModel

from coretray_cli import __version__
from coretray_cli.errors import InputError
from coretray_cli.io.atomic import atomic_file

SCHEMA_VERSION = 1
PROVENANCE_KEYS = ("stage", "schema_version", "coretray_version", "created", "command",
                   "config", "config_sha256", "inputs", "software")
#: Distributions whose version can change coretray's numbers (recorded in ``software``).
SOFTWARE = ("numpy", "scipy", "casadi", "opencv-python-headless", "opencv-python", "h5py")


@dataclass
class Dataset:
    """An array with its units (SI; ``"1"`` for dimensionless, ``"text"`` for strings)."""

    data: Any
    units: str
    description: str = ""


@runtime_checkable
class StageResult(Protocol):
    """What a stage returns: its artifact's datasets and file attributes.

    A result may also define ``group_attrs()``: group name -> attributes.
    """

    def datasets(self) -> Mapping[str, Dataset]:
        """name -> :class:`Dataset` (SI units); names may contain ``/`` for groups."""
        ...

    def attrs(self) -> Mapping[str, Any]:
        """The stage's file attributes (scalars, strings, small lists; dicts as JSON)."""
        ...


def file_sha256(path: str | Path, chunk: int = 1 << 20) -> str:
    """SHA-256 hex digest of the bytes of the file at ``path``, read ``chunk`` bytes at a time."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            h.update(block)
    return h.hexdigest()


def command_line(argv: Iterable[str] | None = None) -> str:
    """The command line ``argv`` (default: the one running), as a shell-quoted string."""
    argv = list(sys.argv if argv is None else argv)
    if argv:
        argv[0] = Path(argv[0]).name
    return shlex.join(argv)


def created_stamp() -> str:
    """UTC time (ISO 8601, seconds) for ``created``: ``$SOURCE_DATE_EPOCH`` if set, else now."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH", "").strip()
    if epoch:
        try:
            when = _dt.datetime.fromtimestamp(int(epoch), _dt.timezone.utc)
        except (ValueError, OverflowError, OSError):
            raise InputError(f"must be whole seconds since 1970, got {epoch!r}",
                             field="SOURCE_DATE_EPOCH") from None
    else:
        when = _dt.datetime.now(_dt.timezone.utc)
    return when.isoformat(timespec="seconds")


@functools.lru_cache(maxsize=1)
def software_versions() -> str:
    """JSON: Python's and :data:`SOFTWARE`'s versions and the CPU kernel variables in force."""
    from importlib import metadata

    out: dict[str, Any] = {"python": platform.python_version()}
    for name in SOFTWARE:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    out["cpu_kernels"] = {k: os.environ.get(k, "") for k in
                          ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES")}
    return json.dumps(out)


def _config_text(config: Any) -> str:
    if config is None:
        return ""
    if isinstance(config, str):
        return config
    if isinstance(config, BaseModel):
        return yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False)
    if isinstance(config, Mapping):
        plain = {k: (v.model_dump(mode="json") if isinstance(v, BaseModel) else v)
                 for k, v in config.items()}
        return yaml.safe_dump(plain, sort_keys=False)
    raise TypeError(f"cannot record config of type {type(config).__name__}")


def _attr_value(value: Any) -> Any:
    if isinstance(value, (bool, np.bool_)):
        return np.uint8(value)
    if value is None:
        return "none"
    if isinstance(value, (dict, list, tuple)) and not (
            isinstance(value, (list, tuple)) and all(isinstance(v, (int, float)) for v in value)):
        return json.dumps(value)
    return value


def _write_dataset(h5: h5py.File, name: str, ds: Dataset) -> None:
    data = ds.data
    arr = np.asarray(data)
    extra: dict[str, Any] = {}
    if arr.dtype == bool:
        arr = arr.astype(np.uint8)
        extra["boolean"] = np.uint8(1)
    if arr.dtype.kind in ("U", "O"):
        arr = np.asarray(arr, dtype=object)
        d = h5.create_dataset(name, data=arr.astype(str).tolist() if arr.ndim else str(arr),
                              dtype=h5py.string_dtype("utf-8"))
    else:
        d = h5.create_dataset(name, data=arr)
    d.attrs["units"] = ds.units
    if ds.description:
        d.attrs["description"] = ds.description
    for k, v in extra.items():
        d.attrs[k] = v


def write_artifact(path: str | Path, stage: str, datasets: Mapping[str, Dataset] | StageResult,
                   *, attrs: Mapping[str, Any] | None = None,
                   group_attrs: Mapping[str, Mapping[str, Any]] | None = None,
                   config: Any = None,
                   inputs: Iterable[str | Path] = (),
                   command: str | None = None) -> Path:
    """Write an artifact atomically and return its path.

    Parameters
    ----------
    path : output file (``.h5``); its folder is created if needed.
    stage : the stage name (``"simulate-tray"``, ``"track"``, ...).
    datasets : name -> :class:`Dataset` (names may contain ``/`` for groups), or a
        :class:`StageResult`, whose datasets, attributes and group attributes are written.
    attrs : stage-specific file attributes (scalars, strings, small lists; dicts go in as
        JSON), added to (and overriding) a result's own.
    group_attrs : group name -> attributes for that group, added to a result's own.
    config : resolved config(s): a pydantic model, a mapping of name -> model, or YAML text.
    inputs : input files; each is recorded with its SHA-256.
    command : the command line; defaults to ``sys.argv``.
    """
    if isinstance(datasets, StageResult):
        datasets, attrs, group_attrs = _layout(datasets, attrs, group_attrs)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cfg_text = _config_text(config)
    input_list = []
    for p in inputs:
        p = Path(p)
        input_list.append({"path": str(p), "sha256": file_sha256(p) if p.is_file() else None})
    created = created_stamp()
    with atomic_file(path) as tmp:
        with h5py.File(tmp, "w") as h5:
            h5.attrs["stage"] = stage
            h5.attrs["schema_version"] = SCHEMA_VERSION
            h5.attrs["coretray_version"] = __version__
            h5.attrs["created"] = created
            h5.attrs["command"] = command if command is not None else command_line()
            h5.attrs["config"] = cfg_text
            h5.attrs["config_sha256"] = hashlib.sha256(cfg_text.encode()).hexdigest()
            h5.attrs["inputs"] = json.dumps(input_list)
            h5.attrs["software"] = software_versions()
            for key, value in (attrs or {}).items():
                if key in PROVENANCE_KEYS:
                    raise ValueError(f"attribute {key!r} is reserved for provenance")
                h5.attrs[key] = _attr_value(value)
            for name, ds in datasets.items():
                if not isinstance(ds, Dataset):
                    raise TypeError(f"dataset {name!r} must be a Dataset (data with units)")
                _write_dataset(h5, name, ds)
            for gname, gattrs in (group_attrs or {}).items():
                grp = h5.require_group(gname)
                for key, value in gattrs.items():
                    grp.attrs[key] = _attr_value(value)
    return path


def _layout(result: StageResult, attrs: Mapping[str, Any] | None,
            group_attrs: Mapping[str, Mapping[str, Any]] | None):
    """A result's datasets, its attributes updated by ``attrs`` and its group attributes
    updated by ``group_attrs``."""
    own_groups = result.group_attrs() if callable(getattr(result, "group_attrs", None)) else {}
    return (result.datasets(), {**result.attrs(), **(attrs or {})},
            {**own_groups, **(group_attrs or {})})


def _decode(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.generic):
        return value.item()
    return value


@dataclass
class Artifact:
    """A loaded artifact: datasets as numpy arrays, their units and the attributes."""

    path: Path
    stage: str
    attrs: dict[str, Any]
    data: dict[str, np.ndarray] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    group_attrs: dict[str, dict[str, Any]] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.data[name]
        except KeyError:
            raise InputError("dataset is missing", file=self.path, field=name) from None

    def __contains__(self, name: str) -> bool:
        return name in self.data

    def found_mask(self, n: int) -> np.ndarray:
        """The ``found`` flags of a track (n bools; all True when the artifact has none),
        an InputError naming the dataset if there are not ``n`` of them."""
        if "found" not in self.data:
            return np.ones(n, dtype=bool)
        found = np.asarray(self.data["found"]).astype(bool).ravel()
        if found.size != n:
            raise InputError(f"{found.size} flags for {n} frames", file=self.path, field="found")
        return found

    @property
    def inputs(self) -> list[dict]:
        return json.loads(self.attrs.get("inputs", "[]"))

    @property
    def config(self) -> Any:
        """The resolved config recorded at write time, parsed from YAML."""
        text = self.attrs.get("config", "")
        return yaml.safe_load(text) if text else None


def read_artifact(path: str | Path, stage: str | Iterable[str] | None = None,
                  required: Iterable[str] = ()) -> Artifact:
    """Load the artifact at ``path``, checking its ``stage`` (one name or several) and that
    the ``required`` datasets exist.

    A missing, truncated or non-HDF5 file, an artifact of another stage, a newer
    schema or a missing dataset raises :class:`InputError` naming the file.
    """
    path = Path(path)
    if not path.exists():
        raise InputError("file not found", file=path)
    expected = None if stage is None else ({stage} if isinstance(stage, str) else set(stage))
    try:
        with h5py.File(path, "r") as h5:
            attrs = {k: _decode(v) for k, v in h5.attrs.items()}
            found_stage = attrs.get("stage")
            if found_stage is None:
                raise InputError("not a coretray artifact (no 'stage' attribute)", file=path)
            if expected is not None and found_stage not in expected:
                want = " or ".join(sorted(expected))
                raise InputError(f"this is a '{found_stage}' artifact; expected {want}",
                                 file=path, field="stage")
            version = int(attrs.get("schema_version", 0))
            if version > SCHEMA_VERSION:
                raise InputError(f"schema_version {version} is newer than this coretray "
                                 f"understands ({SCHEMA_VERSION}); upgrade coretray",
                                 file=path, field="schema_version")
            art = Artifact(path=path, stage=found_stage, attrs=attrs)

            def visit(name: str, obj: Any) -> None:
                if isinstance(obj, h5py.Dataset):
                    value = obj[()]
                    if h5py.check_string_dtype(obj.dtype) is not None:
                        value = np.asarray(obj.asstr()[()], dtype=object) if obj.shape else obj.asstr()[()]
                    elif obj.attrs.get("boolean", 0):
                        value = np.asarray(value).astype(bool)
                    art.data[name] = value
                    art.units[name] = _decode(obj.attrs.get("units", ""))
                elif isinstance(obj, h5py.Group):
                    art.group_attrs[name] = {k: _decode(v) for k, v in obj.attrs.items()}

            h5.visititems(visit)
    except InputError:
        raise
    except (OSError, KeyError, ValueError, RuntimeError) as exc:
        raise InputError(f"not a readable HDF5 artifact (truncated or corrupt?): {exc}",
                         file=path) from None
    for name in required:
        if name not in art.data:
            raise InputError("required dataset is missing", file=path, field=name)
    return art
