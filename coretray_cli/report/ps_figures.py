"""Pelvis-path figures: Fig. 4a (ball sagittal x(t), round trips) and Fig. 4b (the PS fit)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from coretray_cli.errors import InputError
from coretray_cli.identify.ps import (DEFAULT_END_TOLERANCE, DEFAULT_HYSTERESIS, find_round_trips,
                                      find_turning_points)
from coretray_cli.report import sources
from coretray_cli.report.style import COLORS, legend_above, new_figure, save_figure, set_title, styled

_PS_REQUIRED = ("coefficients", "cycle_duration", "s", "x")
_SOURCE_STAGES = ("track", "simulate-tray")


def ps_eval(coefficients: np.ndarray, s: np.ndarray) -> np.ndarray:
    """PS(s) = sum_k a_k s^k (m), coefficients in ascending powers of s in [0, 1]."""
    return np.polynomial.polynomial.polyval(np.asarray(s, float), np.asarray(coefficients, float))


def sagittal_x(source: Any) -> tuple[np.ndarray, np.ndarray]:
    """Time (s) and the ball's world x (m) of the track or simulation ``source``; NaN where
    not found."""
    art = sources.load(source, _SOURCE_STAGES, ("time", "ball_position"))
    t = sources.finite_time(art)
    x = sources.column(art, "ball_position", t.size, index=0).copy()
    x[~art.found_mask(t.size)] = np.nan
    return t, x


def detect_round_trips(t: np.ndarray, x: np.ndarray, *, hysteresis: float = DEFAULT_HYSTERESIS,
                       end_tolerance: float = DEFAULT_END_TOLERANCE,
                       start: str = "first") -> list[tuple[float, float]]:
    """Round trips (end to end and back) of x(t) as (t_start, t_end) pairs (s).

    The segmentation of ``fit-ps`` itself (``hysteresis``, ``end_tolerance`` and
    ``start`` as for :func:`coretray_cli.identify.ps.extract_ps`), for a fit whose list
    is not recorded.
    """
    ok = np.isfinite(x)
    tps = find_turning_points(t[ok], x[ok], hysteresis=hysteresis, end_tolerance=end_tolerance)
    return [(rt.start_time, rt.end_time) for rt in find_round_trips(tps, start=start)]


@dataclass
class RoundTrips:
    """All round trips of a run, which one the PS was fitted to, and where that came from."""

    spans: list[tuple[float, float]]   # (t_start, t_end), s
    selected: int | None               # index into spans, or None
    selected_span: tuple[float, float] | None
    origin: str                        # "recorded by fit-ps" or "detected from x(t)"


def _recorded_spans(ps) -> list[tuple[float, float]] | None:
    """The round trips fit-ps listed (``round_trips/start_time``, ``end_time``), if any."""
    a, b = "round_trips/start_time", "round_trips/end_time"
    if a not in ps or b not in ps:
        return None
    t0, t1 = np.ravel(ps[a]).astype(float), np.ravel(ps[b]).astype(float)
    if t0.size != t1.size:
        raise InputError(f"has {t1.size} entries but {a} has {t0.size}", file=ps.path, field=b)
    return list(zip(t0.tolist(), t1.tolist()))


def round_trips(ps: Any, source: Any) -> RoundTrips:
    """The round trips of ``source`` and the one ``ps`` was fitted to.

    Uses the list fit-ps recorded (datasets ``round_trips/start_time``,
    ``round_trips/end_time``, attr ``cycle_index``); without it, segments x(t)
    again as fit-ps does, with the fit's recorded ``hysteresis``,
    ``end_tolerance`` and ``start_end``. The selected span is the fit's
    ``cycle_start_time`` .. ``cycle_end_time`` when recorded.
    """
    ps = sources.load(ps, "fit-ps", _PS_REQUIRED)
    spans = _recorded_spans(ps)
    origin = "recorded by fit-ps"
    if spans is None:
        t, x = sagittal_x(source)
        attrs = ps.attrs
        start = {"front": "front", "rear": "rear"}.get(attrs.get("start_end"), "first")
        spans = detect_round_trips(t, x, start=start,
                                   hysteresis=float(attrs.get("hysteresis", DEFAULT_HYSTERESIS)),
                                   end_tolerance=float(attrs.get("end_tolerance",
                                                                 DEFAULT_END_TOLERANCE)))
        origin = "detected from x(t)"
    index = ps.attrs.get("cycle_index")
    selected = index if isinstance(index, int) and 0 <= index < len(spans) else None
    t0, t1 = ps.attrs.get("cycle_start_time"), ps.attrs.get("cycle_end_time")
    if isinstance(t0, (int, float)) and isinstance(t1, (int, float)):
        sel_span = (float(t0), float(t1))
    elif selected is not None:
        sel_span = spans[selected]
    else:
        sel_span = None
    return RoundTrips(spans, selected, sel_span, origin)


def make_fig4a(ps: Any, source: Any, path: str | Path, title: str | None = None) -> Path:
    """Fig. 4a: ball sagittal x(t) (m) of ``source``, every round trip shaded, the one the
    fit-ps artifact ``ps`` used in red; written to ``path`` (PNG) under ``title``."""
    ps = sources.load(ps, "fit-ps", _PS_REQUIRED)
    src = sources.load(source, _SOURCE_STAGES, ("time", "ball_position"))
    t, x = sagittal_x(src)
    trips = round_trips(ps, src)
    with styled():
        fig = new_figure((7.0, 3.8))
        ax = fig.subplots()
        if src.stage == "track":
            ax.plot(t, x, ".", ms=2.5, color=COLORS["measured"], label="measured ball x")
        else:
            ax.plot(t, x, color=COLORS["measured"], lw=1.0, label="simulated ball x")
        for k, (a, b) in enumerate(trips.spans):
            ax.axvspan(a, b, color="0.5" if k % 2 else "0.75", alpha=0.18, lw=0)
            ax.text(0.5 * (a + b), 0.985, f"trip {k}", transform=ax.get_xaxis_transform(),
                    ha="center", va="top", fontsize=8, color="0.3")
        if "turning_points/time" in ps and "turning_points/x" in ps:
            tt, xt = np.ravel(ps["turning_points/time"]), np.ravel(ps["turning_points/x"])
            if tt.size == xt.size and tt.size:
                ax.plot(tt, xt, "v", ms=4, mfc="none", color="0.25", label="turning points")
        if trips.selected_span is not None:
            a, b = trips.selected_span
            lab = "selected round trip" + ("" if trips.selected is None else f" ({trips.selected})")
            if "time" in ps and np.size(ps["time"]) == np.size(ps["x"]):
                ts, xs = np.ravel(ps["time"]), np.ravel(ps["x"])   # the samples PS was fitted to
            else:
                m = (t >= a) & (t <= b) & np.isfinite(x)
                ts, xs = t[m], x[m]
            ax.plot(ts, xs, ".", ms=3.5, color=COLORS["selected"], label=lab)
            for edge in (a, b):
                ax.axvline(edge, color=COLORS["selected"], lw=0.8, ls="--")
        lo, hi = np.nanmin(x), np.nanmax(x)
        ax.set_ylim(lo - 0.05 * (hi - lo), hi + 0.14 * (hi - lo))   # room for the trip numbers
        ax.set_xlabel("time t (s)")
        ax.set_ylabel("ball sagittal position x (m)")
        legend_above(ax, ncols=4)
        set_title(fig, title or f"Fig. 4a: ball sagittal x(t), {len(trips.spans)} round trips "
                                f"({trips.origin}), run '{sources.run_name(src)}'",
                  f"{sources.short_path(src.path, 2)}; PS from {sources.short_path(ps.path, 2)}")
        return save_figure(fig, path)


def make_fig4b(ps: Any, path: str | Path, title: str | None = None) -> Path:
    """Fig. 4b: the 5th-order PS polynomial (m) of the fit-ps artifact ``ps`` against the
    normalised phase s, over its points; written to ``path`` (PNG) under ``title``."""
    ps = sources.load(ps, "fit-ps", _PS_REQUIRED)
    coeffs = np.ravel(ps["coefficients"]).astype(float)
    s = np.ravel(ps["s"]).astype(float)
    x = np.ravel(ps["x"]).astype(float)
    if s.size != x.size:
        raise InputError(f"has {x.size} points but s has {s.size}", file=ps.path, field="x")
    if coeffs.size < 1 or not np.all(np.isfinite(coeffs)):
        raise InputError("coefficients must be finite", file=ps.path, field="coefficients")
    duration = float(np.ravel(ps["cycle_duration"])[0])
    form = ps.attrs.get("form", "unknown")
    rms = float(np.sqrt(np.mean((ps_eval(coeffs, s) - x) ** 2))) if s.size else float("nan")
    ss = np.linspace(0.0, 1.0, 400)
    with styled():
        fig = new_figure((6.0, 3.8))
        ax = fig.subplots()
        ax.plot(s, x, ".", ms=4, color=COLORS["selected"], label="selected round trip")
        ax.plot(ss, ps_eval(coeffs, ss), color=COLORS["fit"],
                label=f"PS, degree {coeffs.size - 1} ({form}), RMS residual {1e3 * rms:.2f} mm")
        ax.set_xlabel(f"normalised phase s = t / {duration:.3f} s (1)")
        ax.set_ylabel("PS(s), ball sagittal x (m)")
        legend_above(ax, ncols=1)
        jump = ps_eval(coeffs, 1.0) - ps_eval(coeffs, 0.0)
        set_title(fig, title or "Fig. 4b: pelvis path PS fitted over one round trip",
                  f"{sources.short_path(ps.path, 2)}; cycle {ps.attrs.get('cycle_index', '?')}, "
                  f"PS(1) - PS(0) = {1e3 * jump + 0.0:+.2f} mm")
        return save_figure(fig, path)
