"""Loading YAML configs into strict pydantic models.

All config models derive from :class:`StrictModel` (unknown keys are refused).
:func:`load_config` turns every failure (missing file, YAML syntax, unknown or
missing key, unphysical value) into one :class:`~coretray_cli.errors.InputError`
naming the file, the key and the reason.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from coretray_cli.errors import InputError

M = TypeVar("M", bound=BaseModel)


class StrictModel(BaseModel):
    """Base of every config model: unknown keys are errors, values are frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True)


def _loc(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def validation_message(err: ValidationError) -> tuple[str, str]:
    """Return ``(field, reason)`` of the first error of a pydantic ValidationError ``err``."""
    first = err.errors()[0]
    loc = tuple(p for p in first.get("loc", ()) if not (isinstance(p, str) and p.startswith("function-")))
    field = _loc(loc) or "(top level)"
    kind = first.get("type", "")
    if kind == "extra_forbidden":
        reason = "unknown key"
    elif kind == "missing":
        reason = "required key is missing"
    else:
        reason = first.get("msg", "invalid value")
        if reason.startswith("Value error, "):
            reason = reason[len("Value error, "):]
    n = len(err.errors())
    if n > 1:
        reason += f" (and {n - 1} more problem{'s' if n > 2 else ''})"
    return field, reason


def read_yaml(path: str | Path) -> Any:
    """Parse the YAML file at ``path``; a missing file or bad syntax is an InputError."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("file not found", file=path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read file ({exc.__class__.__name__}: {exc})", file=path) from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "YAML"
        problem = getattr(exc, "problem", None) or str(exc)
        raise InputError(f"malformed YAML: {problem}", file=path, field=where) from None


def parse_config(data: Any, model: type[M], *, source: str | Path = "<config>") -> M:
    """Validate already-parsed data against ``model``; errors name ``source``."""
    if data is None:
        raise InputError("config is empty", file=source)
    if not isinstance(data, dict):
        raise InputError(f"expected a mapping of keys, got {type(data).__name__}", file=source)
    try:
        return model.model_validate(data)
    except ValidationError as err:
        field, reason = validation_message(err)
        raise InputError(reason, file=source, field=field) from None


def load_config(path: str | Path, model: type[M]) -> M:
    """Read the YAML file at ``path`` and validate it as ``model``."""
    return parse_config(read_yaml(path), model, source=path)
