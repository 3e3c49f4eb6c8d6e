"""The sweep YAML: a base tray and walker, the axes of the sweep, and how each design runs.

Example (``configs/sweeps/example.yaml``)::

    name: example
    tray: ../trays/hardware.yaml        # base tray config (paths relative to this file)
    biped: ../biped/paper.yaml          # the walker
    axes:                               # tray config keys (dotted) -> a list or a range
      tray.R: [0.15, 0.20]              # m
      tray.alpha.value_deg: {start: 20, stop: 40, num: 2}
    tilt:                               # one entry, or a list of them (an axis)
      - pump: {ratio: 2.12, amplitude_deg: 7, offset_deg: -12, phase_deg: -90}
    tl: [0.1, 0.2, 0.3]                 # step lengths TL (m), a list or a range
    simulate: {duration: 20, theta0_deg: -72, rate: 100}
    fit_ps: {form: periodic, min_travel_fraction: 0.5}
    gait: {pelvis: [level], step_time: [free], intervals: 32}

``chain: coupled`` (``configs/sweeps/coupled_example.yaml``) solves each design's tray on
the walker instead: the coupled walker of ``coretray solve-gait --tray`` (the ball rolling
in the tray, the tilt motor an input of the gait), one coupled TL sweep per design and no
simulate-tray or fit-ps. Its base tray needs a ``motor`` block; it takes no ``tilt``,
``simulate`` or ``fit_ps`` (the tilt is solved, not given) and none of the gait options
of a ball on a path (``phase``, ``mount``, ``steps_per_cycle``, ``ps_tolerance``); its
``step_time`` is ``free`` (the default) or seconds, its ``impact`` ``locked_tilt`` (the
default) or ``free_tilt``, and it adds ``hip_torque`` (``bounded`` or ``none``: passive
legs) and the ``electrical`` objective.

Tilt entries: ``pump`` (phi = offset + A sin(2 pi f t + phase) with f = ``ratio`` times
the small-oscillation frequency omega_0 / (2 pi) of *each design's* tray at the tilt
``offset``, docs/model.md: a parametric pump that follows the tray), ``profile`` (a
``configs/tilt`` synth profile: its tilt and ball start) or ``log`` (a recorded hall log
CSV or ``track`` artifact: it pumps only the tray it was recorded on).

A *design* is one combination of the tray axes, a tilt entry, a pelvis model and a step
time mode; each is one task whose TL sweep runs inside it. Everything is validated here,
before any task runs: an unknown key, an axis naming a key the tray schema lacks, an empty
axis, a design whose tray config is invalid, a missing file: one :class:`InputError`.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import typing
from dataclasses import dataclass, field
from functools import cached_property
from importlib import metadata
from pathlib import Path
from typing import Any, Iterator, Literal, Optional, Union

from pydantic import BaseModel, Field, field_validator, model_validator

from coretray_cli import __version__
from coretray_cli.config.base import StrictModel, parse_config, read_yaml
from coretray_cli.errors import InputError

#: Pelvis models of MODEL.md §3a.
PELVIS_MODELS = ("level", "bisecting", "torso")
#: Objectives of the gait problem (the same names as ``solve-gait --objective``).
OBJECTIVES = ("auto", "fastest", "effort", "regularised", "feasibility")
#: Objectives only the coupled walker has (``solve-gait --tray --objective``).
COUPLED_OBJECTIVES = ("electrical",)
#: Chains a design can run: "decoupled" (simulate-tray, fit-ps, then solve-gait on the
#: fitted PS) or "coupled" (the ball rolling in its tray on the walker: one coupled
#: solve-gait --tray sweep, no PS).
CHAINS = ("decoupled", "coupled")
#: Gait options of a ball on a path (the decoupled chain's): refused by the coupled chain,
#: with their defaults.
PATH_ONLY_OPTIONS = {"phase": "free", "steps_per_cycle": 1, "mount": "config", "ps_tolerance": 0.0}
#: Gait options of the coupled walker only, with their defaults.
COUPLED_ONLY_OPTIONS = {"hip_torque": "bounded"}
#: Impact models of each chain (the first is the chain's default).
IMPACTS = {"decoupled": ("locked_rail", "free_rail"), "coupled": ("locked_tilt", "free_tilt")}
#: The most tasks a sweep runs without ``--yes``.
DEFAULT_MAX_TASKS = 10_000


class RangeAxis(StrictModel):
    """``num`` values from ``start`` to ``stop`` (both included), evenly spaced."""

    start: float
    stop: float
    num: int = Field(ge=1, le=1_000_000)

    @model_validator(mode="after")
    def _finite(self) -> "RangeAxis":
        if not (math.isfinite(self.start) and math.isfinite(self.stop)):
            raise ValueError("start and stop must be finite")
        if self.num == 1 and self.start != self.stop:
            raise ValueError("num = 1 needs start == stop")
        return self

    def values(self) -> list[float]:
        """The values (rounded to 12 significant digits, so 0.1 + 0.2 reads 0.3)."""
        if self.num == 1:
            return [float(self.start)]
        step = (self.stop - self.start) / (self.num - 1)
        return [float(f"{self.start + i * step:.12g}") for i in range(self.num)]


AxisValues = Union[RangeAxis, list[Any]]


def axis_values(values: AxisValues) -> list[Any]:
    """The values of an axis given as a list or a range."""
    return values.values() if isinstance(values, RangeAxis) else list(values)


class PumpTilt(StrictModel):
    """Parametric pumping relative to each tray's own swing.

    phi(t) = offset + A sin(2 pi f t + phase) (rad), f = ``ratio`` omega_0 / (2 pi) with
    omega_0 the small-oscillation frequency (rad/s) of the design's tray at phi = offset
    (docs/model.md, tray). ``ramp`` (s) fades the amplitude in.
    """

    ratio: float = Field(gt=0.0, le=10.0, description="f / (omega_0 / 2 pi), 1")
    amplitude_deg: float = Field(gt=0.0, le=45.0, description="A, deg")
    offset_deg: float = Field(ge=-45.0, lt=0.0, description="mean tilt, deg (< 0: the ball "
                                                             "swings about theta = 0)")
    phase_deg: float = Field(-90.0, description="deg")
    ramp: float = Field(0.0, ge=0.0, description="s")

    @model_validator(mode="after")
    def _range(self) -> "PumpTilt":
        if abs(self.offset_deg) + self.amplitude_deg > 45.0:
            raise ValueError("|offset_deg| + amplitude_deg exceeds 45 deg of tilt")
        return self


class TiltEntry(StrictModel):
    """One tilt input: exactly one of ``pump``, ``profile`` or ``log``; ``name`` labels it."""

    name: Optional[str] = None
    pump: Optional[PumpTilt] = None
    profile: Optional[str] = Field(None, description="configs/tilt profile YAML")
    log: Optional[str] = Field(None, description="hall log CSV or track artifact")
    theta0_deg: Optional[float] = Field(None, description="ball start (deg); default: the "
                                                          "simulate block's, a profile's own")

    @model_validator(mode="after")
    def _one(self) -> "TiltEntry":
        given = [k for k in ("pump", "profile", "log") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of pump, profile, log"
                             + (f" (got {', '.join(given)})" if given else ""))
        return self

    @property
    def kind(self) -> str:
        """"pump", "profile" or "log"."""
        return next(k for k in ("pump", "profile", "log") if getattr(self, k) is not None)


class SimulateSettings(StrictModel):
    """The simulate-tray stage of each design (SI units)."""

    duration: float = Field(20.0, gt=0.0, le=3600.0, description="simulated time, s")
    theta0_deg: Optional[float] = Field(None, ge=-180.0, le=180.0,
                                        description="ball start, deg (pump and log tilts)")
    thetadot0: float = Field(0.0, description="ball start rate, rad/s")
    rate: float = Field(100.0, gt=0.0, le=10_000.0, description="output rate, Hz")
    tilt_cutoff_hz: float = Field(3.0, gt=0.0, description="smoothing of a tilt log, Hz")
    method: Literal["auto", "erk", "rosenbrock", "bdf", "adams"] = "auto"


class FitPsSettings(StrictModel):
    """The fit-ps stage of each design.

    ``min_travel_fraction``: the fitted round trip must cover at least this fraction of
    the tray's theta range (a ball rocking in the middle of the tray does not travel end
    to end, whatever its turning points say).
    """

    form: Literal["periodic", "unconstrained"] = "periodic"
    cycle: Optional[int] = Field(None, ge=0)
    start: Literal["first", "front", "rear"] = "first"
    min_travel_fraction: float = Field(0.5, ge=0.0, le=1.0)


StepTime = Union[Literal["cycle", "free"], float]


class GaitOptions(StrictModel):
    """The solve-gait stage of each design: two axes (``pelvis``, ``step_time``) and the
    options shared by every design (those of ``coretray solve-gait``, with its defaults).

    ``pelvis`` unset takes the walker config's ``pelvis.model``. The coupled chain
    (``chain: coupled``) uses these options too, but not those of a ball on a path
    (:data:`PATH_ONLY_OPTIONS`); ``hip_torque`` and the ``electrical`` objective are its
    own, as are the impacts ``locked_tilt`` and ``free_tilt``.
    """

    pelvis: Optional[list[Literal["level", "bisecting", "torso"]]] = None
    step_time: list[StepTime] = Field(default_factory=lambda: ["cycle"],
                                      description="cycle (the PS's round trip), free, or s")
    phase: Union[Literal["free"], float] = Field(
        "free", description="ball phase s_0 at the strike: free or a value in [0, 1)")
    steps_per_cycle: int = Field(1, ge=1, le=2)
    mount: Literal["config", "free"] = "config"
    objective: Literal["auto", "fastest", "effort", "regularised", "feasibility",
                       "electrical"] = "auto"
    ps_tolerance: float = Field(0.0, ge=0.0, description="m")
    elastic: bool = True
    impact: Optional[Literal["locked_rail", "free_rail", "locked_tilt", "free_tilt"]] = None
    hip_torque: Literal["bounded", "none"] = Field(
        "bounded", description="coupled chain: bounded (the walker's bounds) or none (passive legs)")
    intervals: int = Field(64, ge=2, le=4096)
    controls: Literal["linear", "quadratic"] = "linear"
    defect_tol: float = Field(1e-3, ge=0.0, description="rad, rad/s")
    max_intervals: int = Field(512, ge=2)
    second_pass: bool = True
    sweep_start: float = Field(0.3, gt=0.0, description="m")
    paper_constraints: bool = False
    multi_swing: bool = False

    @field_validator("pelvis", "step_time")
    @classmethod
    def _not_empty(cls, v: Optional[list]) -> Optional[list]:
        if v is None:
            return v
        if not v:
            raise ValueError("empty axis: give at least one value")
        if len(set(map(str, v))) != len(v):
            raise ValueError("repeated value")
        return v

    @field_validator("step_time")
    @classmethod
    def _positive(cls, v: list) -> list:
        for x in v:
            if not isinstance(x, str) and not (math.isfinite(x) and x > 0):
                raise ValueError(f"a fixed step time must be > 0 s (got {x})")
        return v

    @field_validator("phase")
    @classmethod
    def _phase(cls, v):
        if not isinstance(v, str) and not 0.0 <= v < 1.0:
            raise ValueError("phase must lie in [0, 1)")
        return v

    def solver_options(self, chain: str = "decoupled") -> dict:
        """The options every design's gait solve shares in the ``chain`` (decoupled |
        coupled): everything but the two axes and the other chain's own options."""
        other = COUPLED_ONLY_OPTIONS if chain == "decoupled" else PATH_ONLY_OPTIONS
        return self.model_dump(mode="json", exclude={"pelvis", "step_time", *other})


class SweepSpec(StrictModel):
    """The whole sweep YAML."""

    name: str = Field(description="the sweep's name; an output folder holds one sweep")
    description: str = ""
    chain: Literal["decoupled", "coupled"] = "decoupled"
    tray: str = Field(description="base tray config YAML")
    biped: str = Field(description="walker config YAML")
    axes: dict[str, AxisValues] = Field(default_factory=dict)
    tilt: Optional[list[TiltEntry]] = Field(None, description="decoupled chain only")
    tl: AxisValues
    simulate: SimulateSettings = SimulateSettings()
    fit_ps: FitPsSettings = FitPsSettings()
    gait: GaitOptions = GaitOptions()

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not v.strip():
            raise ValueError("name must not be empty")
        return v

    @field_validator("tilt", mode="before")
    @classmethod
    def _one_tilt(cls, v):
        return [v] if isinstance(v, dict) else v

    @field_validator("tilt")
    @classmethod
    def _tilts(cls, v):
        if v is not None and not v:
            raise ValueError("empty axis: give at least one tilt")
        return v

    @field_validator("tl")
    @classmethod
    def _tl(cls, v):
        vals = axis_values(v)
        if not vals:
            raise ValueError("empty axis: give at least one step length")
        for x in vals:
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not (math.isfinite(x) and x > 0):
                raise ValueError(f"step lengths must be numbers > 0 m (got {x!r})")
        if len(set(vals)) != len(vals):
            raise ValueError("repeated step length")
        return v

    @property
    def tilts(self) -> list[TiltEntry]:
        """The tilt entries (none for the coupled chain)."""
        return list(self.tilt or [])

    @property
    def coupled(self) -> bool:
        """True for ``chain: coupled``."""
        return self.chain == "coupled"


# --------------------------------------------------------------------------- tray schema
def _model_of(annotation: Any) -> type[BaseModel] | None:
    """The pydantic model inside an annotation (``Optional[M]``, ``M``), else None."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        m = _model_of(arg)
        if m is not None:
            return m
    return None


def schema_field(model: type[BaseModel], key: str) -> Any:
    """The pydantic field a dotted ``key`` names in ``model``; ValueError when it has none."""
    parts = key.split(".")
    current: type[BaseModel] | None = model
    info = None
    for i, part in enumerate(parts):
        where = ".".join(parts[:i]) or "the top level"
        if current is None:
            raise ValueError(f"{'.'.join(parts[:i])} is a value, it has no key {part!r}")
        fields = current.model_fields
        if part not in fields:
            raise ValueError(f"the tray schema has no key {part!r} under {where} "
                             f"(keys: {', '.join(fields)})")
        info = fields[part]
        current = _model_of(info.annotation)
    return info


_UNIT_TOKENS = {"kg", "m", "s", "rad", "deg", "N", "1", "Hz", "J", "W", "A", "V", "Ohm"}


def field_units(model: type[BaseModel], key: str) -> str:
    """Units of a config ``key`` of ``model`` from its schema description ("ball mass m,
    kg" -> "kg"); "deg" for a ``_deg`` key, "text" for a string, "1" when the description
    names none."""
    info = schema_field(model, key)
    desc = (info.description or "").split(";")[0]
    tail = desc.rsplit(",", 1)[-1].strip()
    tokens = [t for t in re.split(r"[ /^*]", tail) if t]
    if tokens and all(t in _UNIT_TOKENS or t.isdigit() for t in tokens):
        return tail
    if key.endswith("_deg"):
        return "deg"
    kinds = typing.get_args(info.annotation) or (info.annotation,)
    if str in kinds or _model_of(info.annotation) is not None:
        return "text"
    return "1"


# --------------------------------------------------------------------------- designs
@dataclass(frozen=True)
class TrayAxis:
    """A swept tray config key, its values and units."""

    key: str
    values: list
    units: str


@dataclass(frozen=True)
class TiltChoice:
    """A tilt entry resolved: its label and a plain mapping for the task (paths absolute,
    files with their SHA-256)."""

    label: str
    kind: str
    spec: dict

    def keyed(self) -> dict:
        """What of the tilt enters the task key: everything but the file's path (its
        contents enter through their SHA-256, so a moved file keeps its designs' keys)."""
        return {k: v for k, v in self.spec.items() if k != "path"}


@dataclass(frozen=True)
class Design:
    """One design: its axis values, tray config mapping, tilt (None in the coupled chain)
    and gait variant, and key."""

    index: int
    axis_values: dict
    tray: dict
    tilt: Optional[TiltChoice]
    pelvis: str
    step_time: Any
    key: str

    @property
    def folder_name(self) -> str:
        """``designs/<this>``: the first 16 hex digits of the key."""
        return self.key[:16]

    def label(self) -> str:
        """Short text naming the axis values, e.g. ``tray.R=0.15, tilt=pump x2.12``."""
        parts = [f"{k}={_fmt(v)}" for k, v in self.axis_values.items()]
        return ", ".join(parts)


def _fmt(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def canonical_json(data: Any) -> str:
    """``data`` as JSON with sorted keys and no spaces: the text task keys are hashed from."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=True)


def _sha256(path: Path) -> str:
    from coretray_cli.io.artifacts import file_sha256
    return file_sha256(path)


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "unknown"


@dataclass
class Sweep:
    """A validated sweep: the spec, the base configs and the axes (see :func:`load_sweep`)."""

    spec: SweepSpec
    path: Path
    base_tray: dict
    biped: Any
    tray_axes: list[TrayAxis]
    tilts: list[TiltChoice]
    tls: list[float]
    pelvis: list[str] = field(default_factory=lambda: ["bisecting"])
    step_times: list = field(default_factory=lambda: ["cycle"])
    _trays: dict = field(default_factory=dict, repr=False)

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def n_designs(self) -> int:
        """Number of designs (tasks): the product of the axes' lengths (TL excluded)."""
        return math.prod(self.axis_lengths().values())

    @property
    def chain(self) -> str:
        """The chain every design runs: "decoupled" or "coupled"."""
        return self.spec.chain

    @property
    def _variant_axes(self) -> list[str]:
        return (["tilt"] if self.chain == "decoupled" else []) + ["pelvis", "step_time"]

    def axis_lengths(self) -> dict[str, int]:
        """Each design axis and its number of values (for messages)."""
        out = {a.key: len(a.values) for a in self.tray_axes}
        lengths = {"tilt": len(self.tilts), "pelvis": len(self.pelvis),
                   "step_time": len(self.step_times)}
        out.update({k: lengths[k] for k in self._variant_axes})
        return out

    @property
    def design_axes(self) -> list[str]:
        """Names of the design axes, in order: tray keys, then tilt (decoupled chain only),
        pelvis, step_time."""
        return [a.key for a in self.tray_axes] + self._variant_axes

    def axis_units(self) -> dict[str, str]:
        """Units of every design axis column."""
        out = {a.key: a.units for a in self.tray_axes}
        out.update({k: "text" for k in self._variant_axes})
        return out

    @cached_property
    def shared(self) -> dict:
        """What every task shares: versions, chain, walker, stage settings, TL grid (the
        coupled chain has no simulate-tray or fit-ps stage)."""
        out = {"coretray": __version__, "casadi": _version("casadi"), "chain": self.chain,
               "biped": self.biped.model_dump(mode="json")}
        if self.chain == "decoupled":
            out.update(simulate=self.spec.simulate.model_dump(mode="json"),
                       fit_ps=self.spec.fit_ps.model_dump(mode="json"))
        out.update(gait=self.spec.gait.solver_options(self.chain), tl=list(self.tls))
        return out

    def spec_sha256(self) -> str:
        """SHA-256 of the resolved spec (what the sweep computes)."""
        return hashlib.sha256(canonical_json({
            "spec": self.spec.model_dump(mode="json"), "base_tray": self.base_tray,
            "tilts": [t.spec for t in self.tilts], "shared": self.shared}).encode()).hexdigest()

    def _tray(self, combo: tuple) -> dict:
        """The validated tray config (plain mapping) for one combination of tray-axis values."""
        if combo in self._trays:
            return self._trays[combo]
        from coretray_cli.config.tray import TrayConfig

        data = json.loads(json.dumps(self.base_tray))
        for axis, value in zip(self.tray_axes, combo):
            _set_path(data, axis.key, value)
        label = ", ".join(f"{a.key} = {_fmt(v)}" for a, v in zip(self.tray_axes, combo))
        try:
            cfg = parse_config(data, TrayConfig, source="tray")
        except InputError as exc:
            raise InputError(f"the design with {label or 'the base tray'} is not a valid tray: "
                             f"{exc.field}: {exc.reason}", file=self.path, field="axes") from None
        out = cfg.model_dump(mode="json")
        if len(self._trays) > 4096:
            self._trays.clear()
        self._trays[combo] = out
        return out

    def designs(self) -> Iterator[Design]:
        """Every design, in a fixed order (tray axes outermost, in the YAML's order).

        A design's key hashes its tray, tilt (decoupled chain), pelvis, step time and
        :attr:`shared` (the chain among them)."""
        combos = itertools.product(*[a.values for a in self.tray_axes])
        tilts = self.tilts if self.chain == "decoupled" else [None]
        index = 0
        for combo in combos:
            tray = self._tray(combo)
            for tilt in tilts:
                for pelvis in self.pelvis:
                    for step in self.step_times:
                        values = {a.key: v for a, v in zip(self.tray_axes, combo)}
                        if tilt is not None:
                            values["tilt"] = tilt.label
                        values.update(pelvis=pelvis, step_time=str(step))
                        keyed = {"tray": tray, "pelvis": pelvis, "step_time": step, **self.shared}
                        if tilt is not None:
                            keyed["tilt"] = tilt.keyed()
                        key = hashlib.sha256(canonical_json(keyed).encode()).hexdigest()
                        yield Design(index, values, tray, tilt, pelvis, step, key)
                        index += 1


def _set_path(data: dict, key: str, value: Any) -> None:
    parts = key.split(".")
    node = data
    for part in parts[:-1]:
        if not isinstance(node.get(part), dict):
            node[part] = {}
        node = node[part]
    node[parts[-1]] = value


def _resolve(base: Path, text: str) -> Path:
    p = Path(text).expanduser()
    return p if p.is_absolute() else (base / p)


def _tilt_choice(entry: TiltEntry, base: Path, source: Path, k: int, sim: SimulateSettings) -> TiltChoice:
    field_name = f"tilt[{k}]"
    spec: dict = {"kind": entry.kind, "theta0_deg": entry.theta0_deg}
    if entry.pump is not None:
        p = entry.pump
        spec["pump"] = p.model_dump(mode="json")
        label = entry.name or f"pump x{p.ratio:g} {p.amplitude_deg:g}deg"
        if entry.theta0_deg is None and sim.theta0_deg is None:
            raise InputError("a pump tilt needs the ball's start: set simulate.theta0_deg or "
                             "the entry's theta0_deg", file=source, field=field_name)
    else:
        text = entry.profile if entry.profile is not None else entry.log
        path = _resolve(base, text).resolve()
        if not path.is_file():
            raise InputError("file not found", file=path, field=f"{field_name}.{entry.kind}")
        spec["path"] = str(path)
        spec["sha256"] = _sha256(path)
        label = entry.name or path.stem
        if entry.log is not None and entry.theta0_deg is None and sim.theta0_deg is None:
            import h5py

            if not h5py.is_hdf5(path):
                raise InputError("a CSV tilt log has no ball angle to start from: set "
                                 "simulate.theta0_deg or the entry's theta0_deg",
                                 file=source, field=f"{field_name}.log")
        if entry.profile is not None:
            from coretray_cli.config.tilt_profile import CsvTilt, load_tilt_profile

            profile = load_tilt_profile(path)
            if isinstance(profile.tilt, CsvTilt):
                csv = _resolve(path.parent, profile.tilt.path).resolve()
                if not csv.is_file():
                    raise InputError("file not found", file=csv, field="tilt.path")
                spec["csv_sha256"] = _sha256(csv)
    return TiltChoice(label=label, kind=entry.kind, spec=spec)


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate the sweep YAML at ``path`` (InputError naming the file, the key and
    the reason)."""
    from coretray_cli.config.biped import load_biped
    from coretray_cli.config.tray import TrayConfig

    path = Path(path)
    spec = parse_config(read_yaml(path), SweepSpec, source=path)
    base = path.parent
    tray_path = _resolve(base, spec.tray)
    base_tray = read_yaml(tray_path)
    tray_cfg = parse_config(base_tray, TrayConfig, source=tray_path)
    check_chain(spec, path, tray_cfg, tray_path)
    biped = load_biped(_resolve(base, spec.biped))

    axes = []
    for key, raw in spec.axes.items():
        where = f"axes.{key}"
        try:
            schema_field(TrayConfig, key)
        except ValueError as exc:
            raise InputError(str(exc), file=path, field=where) from None
        values = axis_values(raw)
        if not values:
            raise InputError("empty axis: give at least one value", file=path, field=where)
        if len({canonical_json(v) for v in values}) != len(values):
            raise InputError("repeated value", file=path, field=where)
        axes.append(TrayAxis(key, values, field_units(TrayConfig, key)))
    tilts = [_tilt_choice(e, base, path, k, spec.simulate) for k, e in enumerate(spec.tilts)]
    labels = [t.label for t in tilts]
    if len(set(labels)) != len(labels):
        raise InputError(f"two tilt entries have the same label ({', '.join(labels)}); give "
                         f"them distinct names", file=path, field="tilt")
    lo, hi = biped.step_time
    step_times = list(spec.gait.step_time)
    if spec.coupled and "step_time" not in spec.gait.model_fields_set:
        step_times = ["free"]          # the coupled walker has no cycle: solve-gait --tray's
    for st in step_times:
        if not isinstance(st, str) and not lo <= st <= hi:
            raise InputError(f"{st} s is outside the walker's step_time bounds [{lo}, {hi}] s",
                             file=path, field="gait.step_time")
    tls = [float(x) for x in axis_values(spec.tl)]
    pelvis = spec.gait.pelvis or [getattr(getattr(biped, "pelvis", None), "model", "level")]
    from coretray_cli.sweep.gaits import check_gait_options

    try:
        check_gait_options(biped, tls, pelvis)
    except InputError as exc:
        raise InputError(exc.reason, file=path, field="tl" if "--tl" in (exc.field or "") else
                         "gait.pelvis") from None
    return Sweep(spec=spec, path=path, base_tray=base_tray, biped=biped, tray_axes=axes,
                 tilts=tilts, tls=tls, pelvis=list(pelvis), step_times=step_times)


def check_chain(spec: SweepSpec, path: Path, tray_cfg: Any, tray_path: Path) -> None:
    """Refuse keys of ``spec`` (read from ``path``) that its chain does not use, and a
    coupled chain's base tray ``tray_cfg`` (from ``tray_path``) without a motor block
    (InputError naming the key, exit 2)."""
    gait = spec.gait
    given = gait.model_fields_set
    if spec.chain == "decoupled":
        if spec.tilt is None:
            raise InputError("the decoupled chain pumps each tray: give at least one tilt entry",
                             file=path, field="tilt")
        for key, default in COUPLED_ONLY_OPTIONS.items():
            if getattr(gait, key) != default:
                raise InputError("applies to the coupled chain only (chain: coupled)",
                                 file=path, field=f"gait.{key}")
        if gait.objective in COUPLED_OBJECTIVES:
            raise InputError("the electrical objective is the coupled chain's (its tilt motor); "
                             "use chain: coupled", file=path, field="gait.objective")
    else:
        if spec.tilt is not None:
            raise InputError("the coupled chain takes no tilt axis (the tilt is solved with the "
                             "gait, by the tray's motor): remove the tilt key", file=path,
                             field="tilt")
        for block in ("simulate", "fit_ps"):
            if block in spec.model_fields_set:
                raise InputError("the coupled chain has no simulate-tray or fit-ps stage: remove "
                                 "the key", file=path, field=block)
        for key, default in PATH_ONLY_OPTIONS.items():
            if getattr(gait, key) != default:
                raise InputError("does not apply to the coupled chain: its ball follows no path",
                                 file=path, field=f"gait.{key}")
        if "step_time" in given and "cycle" in gait.step_time:
            raise InputError("the coupled walker has no cycle of its own (no PS): give free or "
                             "seconds", file=path, field="gait.step_time")
        if tray_cfg.motor is None:
            from coretray_cli.commands.coupled_gait import require_motor
            require_motor(tray_cfg, tray_path)
    impacts = IMPACTS[spec.chain]
    if gait.impact is not None and gait.impact not in impacts:
        raise InputError(f"the {spec.chain} chain's impacts are {' and '.join(impacts)}",
                         file=path, field="gait.impact")
