"""Ball-tray figures: Fig. 3b (designs under one tilt) and Figs. 3c/3d (sim vs measured)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from coretray_cli.errors import InputError
from coretray_cli.report import sources
from coretray_cli.report.style import COLORS, legend_above, new_figure, save_figure, set_title, styled

_DEG = 180.0 / np.pi


@dataclass
class SimVsMeasured:
    """Simulated theta interpolated to the measured frames (rad) and their RMS difference."""

    time: np.ndarray          # s, measured frames used (found, inside the simulated span)
    theta_measured: np.ndarray  # rad
    theta_simulated: np.ndarray  # rad, simulation linearly interpolated to `time`
    rms_rad: float

    @property
    def rms_deg(self) -> float:
        """RMS of theta_sim - theta_meas in degrees."""
        return self.rms_rad * _DEG


def compare_theta(sim: Any, track: Any) -> SimVsMeasured:
    """The simulation ``sim`` against the measured theta of ``track`` over the found frames.

    The simulation's theta(t) is interpolated linearly to the track's frame
    times; frames flagged not found, with NaN theta, or outside the simulated
    time span are left out. RMS = sqrt(mean((theta_sim - theta_meas)^2)).
    """
    sim = sources.load(sim, "simulate-tray", ("time", "theta"))
    track = sources.load(track, "track", ("time", "theta", "found"))
    ts = sources.finite_time(sim)
    th_s = sources.column(sim, "theta", ts.size)
    tm = sources.finite_time(track)
    th_m = sources.column(track, "theta", tm.size)
    found = np.asarray(track["found"], dtype=bool).ravel()
    if found.size != tm.size:
        raise InputError(f"has {found.size} rows but time has {tm.size}",
                         file=track.path, field="found")
    use = found & np.isfinite(th_m) & (tm >= ts[0]) & (tm <= ts[-1])
    if not np.any(use):
        raise InputError(f"no found frame lies inside the simulated time span "
                         f"[{ts[0]:.3f}, {ts[-1]:.3f}] s of {sim.path}",
                         file=track.path, field="time")
    if not np.all(np.isfinite(th_s)):
        raise InputError("simulated theta contains NaN or inf", file=sim.path, field="theta")
    th_i = np.interp(tm[use], ts, th_s)
    rms = float(np.sqrt(np.mean((th_i - th_m[use]) ** 2)))
    return SimVsMeasured(tm[use], th_m[use], th_i, rms)


def _tilt_source(art) -> str:
    """File name of the tilt input a simulation was driven by, from its recorded inputs."""
    for entry in art.inputs:
        p = Path(str(entry.get("path", "")))
        if p.suffix.lower() not in (".yaml", ".yml") and p.name:
            return sources.short_path(p, 2)
    return "(input not recorded)"


def make_fig3b(sims: Sequence[Any], path: str | Path, title: str | None = None) -> Path:
    """Fig. 3b: theta(t) (deg) of several tray designs, tilt phi(t) (deg) beneath.

    ``sims`` are ``simulate-tray`` artifacts of different trays driven by the
    same tilt; each curve is labelled with the tray ``name`` of its config. Written
    to ``path`` (PNG) under ``title`` (default: one naming the designs).
    """
    if not sims:
        raise ValueError("make_fig3b needs at least one simulation")
    arts = [sources.load(s, "simulate-tray", ("time", "theta", "phi")) for s in sims]
    series = []
    for art in arts:
        t = sources.finite_time(art)
        series.append((art, t, sources.column(art, "theta", t.size),
                       sources.column(art, "phi", t.size)))
    ref_t, ref_phi = series[0][1], series[0][3]
    same_tilt = all(
        np.allclose(np.interp(ref_t, t, phi), ref_phi, atol=np.deg2rad(0.01))
        for _, t, _, phi in series[1:])
    with styled():
        fig = new_figure((7.0, 5.0))
        ax, ax_phi = fig.subplots(2, 1, sharex=True, height_ratios=[2.4, 1])
        for art, t, theta, phi in series:
            c = sources.damping_c(art)
            details = [d for d in (sources.tray_design(art),
                                   None if c is None else f"c = {c:.3g} N m s/rad") if d]
            label = sources.tray_name(art) + (f": {', '.join(details)}" if details else "")
            ax.plot(t, theta * _DEG, label=label)
            if not same_tilt:
                ax_phi.plot(t, phi * _DEG, lw=1.0, label=sources.tray_name(art))
        if same_tilt:
            ax_phi.plot(ref_t, ref_phi * _DEG, color=COLORS["tilt"], lw=1.1)
        else:
            ax_phi.legend(loc="upper right", title="tilt inputs differ", fontsize=7)
        ax.set_ylabel(r"ball angle $\theta$ (deg)")
        legend_above(ax, ncols=1 if len(series) <= 4 else 2)
        ax_phi.set_ylabel(r"tilt $\phi$ (deg)")
        ax_phi.set_xlabel("time t (s)")
        folders = sorted({sources.short_path(Path(a.path).parent, 2) for a in arts})
        set_title(fig, title or f"Fig. 3b: ball angle of {len(arts)} tray designs under one tilt input",
                  f"tilt: {_tilt_source(arts[0])}; simulate-tray artifacts in {', '.join(folders)}")
        return save_figure(fig, path)


def make_fig3cd(sim: Any, track: Any, path: str | Path, panel: str = "3c",
                title: str | None = None) -> tuple[Path, float]:
    """Figs. 3c/3d: the simulation ``sim`` against the measured theta(t) (deg) of ``track``,
    residual beneath; written to ``path`` (PNG) as Fig. ``panel`` under ``title``.

    Returns the figure's path and the RMS difference in degrees (as in the legend).
    """
    sim = sources.load(sim, "simulate-tray", ("time", "theta"))
    track = sources.load(track, "track", ("time", "theta", "found"))
    cmp_ = compare_theta(sim, track)
    ts = sources.finite_time(sim)
    th_s = sources.column(sim, "theta", ts.size)
    c = sources.damping_c(sim)
    with styled():
        fig = new_figure((7.0, 4.8))
        ax, ax_r = fig.subplots(2, 1, sharex=True, height_ratios=[2.4, 1])
        ax.plot(cmp_.time, cmp_.theta_measured * _DEG, ".", ms=2.5,
                color=COLORS["measured"], label=f"measured (camera, {cmp_.time.size} frames)")
        ax.plot(ts, th_s * _DEG, color=COLORS["simulated"],
                label=f"simulated (RMS difference {cmp_.rms_deg:.3f} deg)")
        ax.set_ylabel(r"ball angle $\theta$ (deg)")
        legend_above(ax, ncols=2)
        ax_r.plot(cmp_.time, (cmp_.theta_simulated - cmp_.theta_measured) * _DEG, lw=0.9,
                  color=COLORS["fit"])
        ax_r.axhline(0.0, color=COLORS["ground"], lw=0.8)
        ax_r.set_ylabel(r"sim $-$ meas (deg)")
        ax_r.set_xlabel("time t (s)")
        ctitle = f", c = {c:.4g} N m s/rad" if c is not None else ""
        kind = track.attrs.get("kind")
        kind = f" ({str(kind).replace('_', ' ')})" if isinstance(kind, str) and kind else ""
        set_title(fig, title or f"Fig. {panel}: simulated vs measured ball angle, "
                                f"run '{sources.run_name(track)}'{kind}",
                  f"{sources.short_path(track.path, 2)} vs {sources.short_path(sim.path, 2)}; "
                  f"tray '{sources.tray_name(sim)}'{ctitle}")
        return save_figure(fig, path), cmp_.rms_deg
