"""Gait figures: Fig. 4c (states and inputs of one gait), Fig. 4d (stick-figure frames)
and the TL sweep (feasibility, step time, peak inputs, minimum normal force)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.lines import Line2D

from coretray_cli.errors import InputError
from coretray_cli.report import sources
from coretray_cli.report.style import COLORS, legend_above, new_figure, save_figure, set_title, styled
from coretray_cli.report.walker import Gait, points

#: Datasets of the solve-gait ``summary/`` table the sweep figure reads.
SUMMARY = ("TL", "feasible", "t_f", "peak_u1", "peak_u2", "min_FN")


def _gait_caption(gait: Gait) -> str:
    status = "feasible" if gait.feasible else "INFEASIBLE"
    made = [f"biped '{gait.biped}'" if gait.biped else "",
            f"PS from {gait.ps_source}" if gait.ps_source else ""]
    made = ", ".join(m for m in made if m)
    return (f"{gait.source} [{gait.group}]" + (f" ({made})" if made else "") +
            f"; TL = {gait.tl:.3f} m, t_f = {gait.t_f:.3f} s, r = {gait.r:g} m, {status}")


def _u_time(gait: Gait) -> np.ndarray:
    """Times of the inputs: the nodes, or interval starts for piecewise-constant u."""
    return gait.time if gait.u.shape[0] == gait.time.size else gait.time[:-1]


def _validity_legend(fig) -> None:
    """The legend of the gait markers: filled valid, open failing a check, x infeasible."""
    handles = [Line2D([], [], ls="none", marker="o", ms=3.5, color=COLORS["stance"]),
               Line2D([], [], ls="none", marker="o", ms=4, mfc="none", color=COLORS["stance"]),
               Line2D([], [], ls="none", marker="x", ms=5, color=COLORS["infeasible"])]
    labels = ["feasible, physically valid", "feasible, a validity check fails", "infeasible"]
    fig.legend(handles, labels, loc="outside lower center", ncols=3, frameon=False)


def make_fig4c(gait: Gait, path: str | Path, title: str | None = None) -> Path:
    """Fig. 4c: q_st, q_sw (rad), d_t (m), u1 (N m) and u2 (N) of one ``gait`` against time,
    written to ``path`` (PNG) under ``title`` (default: one naming the gait)."""
    t = gait.time - gait.time[0]
    tu = _u_time(gait) - gait.time[0]
    step = gait.u.shape[0] != gait.time.size
    with styled():
        fig = new_figure((7.0, 6.4))
        ax_q, ax_d, ax_u1, ax_u2 = fig.subplots(4, 1, sharex=True, height_ratios=[1.5, 1, 1, 1])
        ax_q.plot(t, gait.x[:, 0], color=COLORS["stance"], label=r"$q_{st}$ stance leg")
        ax_q.plot(t, gait.x[:, 1], color=COLORS["swing"], label=r"$q_{sw}$ swing leg")
        ax_q.set_ylabel("leg angle (rad)")
        legend_above(ax_q, ncols=2)
        ax_d.plot(t, gait.x[:, 2], color=COLORS["pelvis"], label=r"$d_t$")
        if gait.d_t_des is not None:
            ax_d.plot(t, gait.d_t_des, color=COLORS["fit"], lw=1.0, ls="--",
                      label=r"mount offset + PS($t / t_f$)")
            ax_d.legend(loc="best", fontsize=7.5)
        ax_d.set_ylabel(r"pelvis mass $d_t$ (m)")
        kw = {"drawstyle": "steps-post"} if step else {}
        ax_u1.plot(tu, gait.u[:, 0], color=COLORS["fit"], **kw)
        ax_u1.set_ylabel(r"$u_1$ hip (N m)")
        ax_u2.plot(tu, gait.u[:, 1], color=COLORS["fit"], **kw)
        ax_u2.set_ylabel(r"$u_2$ pelvis (N)")
        ax_u2.set_xlabel("time in step t (s)")
        set_title(fig, title or f"Fig. 4c: joint angles, pelvis-mass position and inputs, "
                                f"TL = {gait.tl:.2f} m gait", _gait_caption(gait))
        return save_figure(fig, path)


def make_fig4d(gait: Gait, path: str | Path, n_frames: int = 8,
               title: str | None = None) -> Path:
    """Fig. 4d: ``n_frames`` stick-figure frames of the step of ``gait``, one panel each
    (2 rows), written to ``path`` (PNG) under ``title`` (default: one naming the gait).

    Stance leg blue, swing leg orange (leg point masses at distance a from
    each foot when the config records a), the hip, the pelvis mass (square) on
    its horizontal rail through the hip (docs/model.md, walker) and the ground line; the
    whole step's hip and pelvis-mass paths are drawn dotted in every panel.
    """
    if n_frames < 2:
        raise ValueError("n_frames must be >= 2")
    t = gait.time - gait.time[0]
    tk = np.linspace(0.0, t[-1], n_frames)
    xk = np.column_stack([np.interp(tk, t, gait.x[:, j]) for j in range(3)])
    pk = points(xk, gait.r)
    full = points(gait.x[:, :3], gait.r)
    d_lo, d_hi = float(np.min(gait.x[:, 2])), float(np.max(gait.x[:, 2]))
    xs = np.concatenate([full["swing"][:, 0], full["pelvis"][:, 0], full["hip"][:, 0] + d_lo, [0.0]])
    xlim = (xs.min() - 0.08 * gait.r, xs.max() + 0.08 * gait.r)
    ylim = (-0.08 * gait.r, 1.1 * gait.r)
    ncols = int(np.ceil(n_frames / 2))
    panel_w = 6.9 / ncols                                        # in, panels share the width
    panel_h = panel_w * (ylim[1] - ylim[0]) / (xlim[1] - xlim[0])
    height = float(np.clip(2 * panel_h + 1.9, 3.5, 8.0))         # titles, labels and legend
    with styled():
        fig = new_figure((7.5, round(height, 2)))
        axes = fig.subplots(2, ncols, sharex=True, sharey=True, squeeze=False).ravel()
        gx = np.array(xlim)
        for i, ax in enumerate(axes):
            if i >= n_frames:
                ax.set_visible(False)
                continue
            hip, sw, pel = pk["hip"][i], pk["swing"][i], pk["pelvis"][i]
            ax.plot(gx, -np.tan(gait.gamma) * gx, color=COLORS["ground"], lw=2.0)
            ax.plot(*full["hip"].T, color="0.5", lw=0.7, ls=":")
            ax.plot(*full["pelvis"].T, color=COLORS["pelvis"], lw=0.8, ls=":")
            ax.plot([hip[0] + d_lo - 0.03, hip[0] + d_hi + 0.03], [hip[1], hip[1]],
                    color="0.3", lw=1.0)
            ax.plot([0.0, hip[0]], [0.0, hip[1]], color=COLORS["stance"], lw=2.2,
                    solid_capstyle="round", label="stance leg")
            ax.plot([hip[0], sw[0]], [hip[1], sw[1]], color=COLORS["swing"], lw=2.2,
                    solid_capstyle="round", label="swing leg")
            if gait.a is not None:           # leg point masses at distance a from each foot
                f = gait.a / gait.r
                for foot, col in (((0.0, 0.0), COLORS["stance"]), (sw, COLORS["swing"])):
                    ax.plot(foot[0] + f * (hip[0] - foot[0]), foot[1] + f * (hip[1] - foot[1]),
                            "o", ms=4, mfc="w", mec=col, mew=1.2)
            ax.plot(*hip, "o", ms=5, color="k")
            ax.plot(*pel, "s", ms=8, mfc=COLORS["pelvis"], mec="k", mew=0.6,
                    label="pelvis mass on rail")
            ax.set_title(f"t = {tk[i]:.2f} s", fontsize=8.5)
            ax.set_aspect("equal")
            ax.grid(False)
        axes[0].set_xlim(*xlim)
        axes[0].set_ylim(*ylim)
        for ax in axes[ncols * (2 - 1):]:
            ax.set_xlabel("sagittal x (m)")
        for ax in axes[::ncols]:
            ax.set_ylabel("height z (m)")
        _validity_legend(fig)
        set_title(fig, title or f"Fig. 4d: {n_frames} frames of the TL = {gait.tl:.2f} m gait",
                  _gait_caption(gait))
        return save_figure(fig, path)


def sweep_table(source: Any) -> dict[str, np.ndarray]:
    """The ``summary/`` table of the solve-gait artifact ``source`` as 1-D arrays sorted by TL."""
    art = sources.load(source, "solve-gait", [f"summary/{k}" for k in SUMMARY])
    tl = np.ravel(art["summary/TL"]).astype(float)
    table = {}
    for key in list(SUMMARY) + ["strikes_valid", "swing_valid"]:
        name = f"summary/{key}"
        if name not in art:
            continue
        col = np.ravel(art[name])
        if col.size != tl.size:
            raise InputError(f"has {col.size} rows but summary/TL has {tl.size}",
                             file=art.path, field=name)
        table[key] = col
    order = np.argsort(tl)
    out = {k: (v[order].astype(bool) if k in ("feasible", "strikes_valid", "swing_valid") else
               v[order].astype(float)) for k, v in table.items()}
    out["_path"] = np.array(sources.short_path(art.path, 2))
    return out


def _readable_ylim(ax, y: np.ndarray) -> None:
    """No offset notation, and at least +-5 % of the values' size shown (flat curves stay flat)."""
    ax.ticklabel_format(axis="y", useOffset=False)
    if y.size == 0:
        return
    lo, hi = float(y.min()), float(y.max())
    half = max(0.5 * (hi - lo), 0.05 * max(abs(lo), abs(hi)), 1e-9)
    mid = 0.5 * (lo + hi)
    ax.set_ylim(mid - 1.15 * half, mid + 1.15 * half)


def make_tl_sweep(source: Any, path: str | Path, title: str | None = None) -> Path:
    """TL sweep of the solve-gait artifact ``source``: step time t_f (s), peak |u1| (N m),
    peak |u2| (N), min F_N (N) against TL (m), written to ``path`` (PNG) under ``title``.

    Filled markers: feasible and physically valid (strikes and, where recorded,
    one forward swing); open: feasible but a check fails; red crosses along the
    TL axis: infeasible (their last iterate means nothing, so no value is drawn).
    """
    tab = sweep_table(source)
    tl, feas = tab["TL"], tab["feasible"]
    valid = tab.get("strikes_valid", np.ones_like(feas)) & feas
    if "swing_valid" in tab:
        valid = valid & tab["swing_valid"]
    open_ = feas & ~valid
    panels = [("t_f", "step time $t_f$ (s)"), ("peak_u1", r"peak $|u_1|$ (N m)"),
              ("peak_u2", r"peak $|u_2|$ (N)"), ("min_FN", r"min $F_N$ (N)")]
    with styled():
        fig = new_figure((7.0, 5.4))
        axes = fig.subplots(2, 2, sharex=True).ravel()
        for ax, (key, label) in zip(axes, panels):
            y = tab[key]
            ax.plot(tl[feas], y[feas], color=COLORS["stance"], lw=0.8, alpha=0.6)
            ax.plot(tl[valid], y[valid], "o", ms=3.5, color=COLORS["stance"],
                    label="feasible, physically valid")
            ax.plot(tl[open_], y[open_], "o", ms=4, mfc="none", color=COLORS["stance"],
                    label="feasible, a validity check fails")
            if (~feas).any():     # an empty unclipped artist on an axis transform breaks the layout
                ax.plot(tl[~feas], np.full(int((~feas).sum()), 0.03), "x", ms=5,
                        color=COLORS["infeasible"], label="infeasible",
                        transform=ax.get_xaxis_transform(), clip_on=False)
            ax.set_ylabel(label)
            shown = y[feas & np.isfinite(y)]
            _readable_ylim(ax, shown if shown.size else y[np.isfinite(y)])
            if key == "min_FN":                    # walking needs F_N > 0: show the zero
                ax.axhline(0.0, color=COLORS["ground"], lw=0.8)
                lo, hi = ax.get_ylim()
                ax.set_ylim(min(lo, -0.05 * abs(hi)), max(hi, 0.05 * abs(lo)))
        for ax in axes[2:]:
            ax.set_xlabel("step length TL (m)")
        _validity_legend(fig)
        set_title(fig, title or f"TL sweep: {int(feas.sum())} of {tl.size} step lengths feasible, "
                                f"{int(valid.sum())} physically valid",
                  f"{tab['_path']}; TL {tl.min():.2f} to {tl.max():.2f} m")
        return save_figure(fig, path)
