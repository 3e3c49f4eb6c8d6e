"""Parsers of the command line's compound option values (step-length lists, times, phases)."""

from __future__ import annotations

import math

from coretray_cli.errors import InputError


def parse_tl(text: str) -> list[float]:
    """``"0.3"``, ``"0.1,0.2"`` or ``"start:stop:step"`` (stop included) as a list of TL (m).

    Raises InputError naming ``--tl``; every value must be a finite number > 0.
    """
    text = text.strip()
    try:
        if ":" in text:
            parts = text.split(":")
            if len(parts) != 3:
                raise ValueError("a range is start:stop:step")
            a, b, step = (float(p) for p in parts)
            if not step > 0 or b < a:
                raise ValueError("a range needs step > 0 and stop >= start")
            n = int(math.floor((b - a) / step + 1e-9)) + 1
            values = [round(a + i * step, 10) for i in range(n)]
        else:
            values = [float(p) for p in text.split(",") if p.strip()]
    except ValueError as exc:
        raise InputError(f"cannot read {text!r}: {exc}", field="--tl") from None
    if not values or any(not (math.isfinite(t) and t > 0) for t in values):
        raise InputError("step lengths must be finite and > 0 m", field="--tl")
    return values


def parse_step_time(text: str) -> str | float:
    """``cycle``, ``free`` or a step time in seconds (> 0)."""
    t = text.strip().lower()
    if t in ("cycle", "free"):
        return t
    try:
        value = float(t)
    except ValueError:
        raise InputError(f"expected cycle, free or seconds, got {text!r}", field="--step-time") from None
    if not (math.isfinite(value) and value > 0):
        raise InputError("must be > 0 s", field="--step-time")
    return value


def parse_phase(text: str) -> str | float:
    """``free`` or the ball's phase at the strike, a value in [0, 1)."""
    t = text.strip().lower()
    if t == "free":
        return t
    try:
        value = float(t)
    except ValueError:
        raise InputError(f"expected free or a value in [0, 1), got {text!r}", field="--phase") from None
    if not (math.isfinite(value) and 0.0 <= value < 1.0):
        raise InputError(f"{value:g} is outside [0, 1)", field="--phase")
    return value
