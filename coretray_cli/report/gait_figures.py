"""Gait figures: Fig. 4c (states and inputs of one gait), Fig. 4d (stick-figure frames)
and the TL sweep (feasibility, step time, peak inputs, minimum normal force)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import colormaps
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize

from coretray_cli.errors import InputError
from coretray_cli.report import sources
from coretray_cli.report.style import COLORS, legend_above, new_figure, save_figure, set_title, styled
from coretray_cli.report.walker import Gait, points

#: Datasets of the solve-gait ``summary/`` table the sweep figure reads.
SUMMARY = ("TL", "feasible", "t_f", "peak_u1", "peak_u2", "min_FN")


def _gait_caption(gait: Gait) -> str:
    status = "feasible" if gait.feasible else "INFEASIBLE"
    return (f"{gait.source} [{gait.group}]; TL = {gait.tl:.3f} m, t_f = {gait.t_f:.3f} s, "
            f"r = {gait.r:g} m, {status}")


def _u_time(gait: Gait) -> np.ndarray:
    """Times of the inputs: the nodes, or interval starts for piecewise-constant u."""
    return gait.time if gait.u.shape[0] == gait.time.size else gait.time[:-1]


def make_fig4c(gait: Gait, path: str | Path, title: str | None = None) -> Path:
    """Fig. 4c: q_st, q_sw (rad), d_t (m), u1 (N m) and u2 (N) of one gait against time."""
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
        ax_d.plot(t, gait.x[:, 2], color=COLORS["pelvis"])
        ax_d.set_ylabel(r"$d_t$ (m)")
        kw = {"drawstyle": "steps-post"} if step else {}
        ax_u1.plot(tu, gait.u[:, 0], color=COLORS["fit"], **kw)
        ax_u1.set_ylabel(r"$u_1$ hip (N m)")
        ax_u2.plot(tu, gait.u[:, 1], color=COLORS["fit"], **kw)
        ax_u2.set_ylabel(r"$u_2$ pelvis (N)")
        ax_u2.set_xlabel("time in step t (s)")
        set_title(fig, title or f"Fig. 4c: joint angles, pelvis-mass position and inputs, "
                                f"TL = {gait.tl:.2f} m gait", _gait_caption(gait))
        return save_figure(fig, path)


def make_fig4d(gait: Gait, path: str | Path, n_frames: int = 9,
               title: str | None = None) -> Path:
    """Fig. 4d: stick-figure frames over one step, coloured by time.

    Legs (stance solid, swing dashed), the hip, the pelvis mass on its
    horizontal rail through the hip (MODEL.md §3) and the ground line; the
    paths of the hip and of the pelvis mass are traced.
    """
    if n_frames < 2:
        raise ValueError("n_frames must be >= 2")
    t = gait.time - gait.time[0]
    tk = np.linspace(0.0, t[-1], n_frames)
    xk = np.column_stack([np.interp(tk, t, gait.x[:, j]) for j in range(3)])
    pk = points(xk, gait.r)
    full = points(gait.x[:, :3], gait.r)
    cmap = colormaps["viridis"]
    norm = Normalize(0.0, t[-1])
    d_lo, d_hi = float(np.min(gait.x[:, 2])), float(np.max(gait.x[:, 2]))
    with styled():
        fig = new_figure((7.0, 5.0))
        ax = fig.subplots()
        xs = np.concatenate([full["swing"][:, 0], full["pelvis"][:, 0], [0.0]])
        xlim = (xs.min() - 0.1 * gait.r, xs.max() + 0.1 * gait.r)
        gx = np.array(xlim)
        ax.plot(gx, -np.tan(gait.gamma) * gx, color=COLORS["ground"], lw=2.0, label="ground")
        ax.plot(*full["hip"].T, color="0.4", lw=0.8, ls=":", label="hip path")
        ax.plot(*full["pelvis"].T, color=COLORS["pelvis"], lw=0.9, ls=":",
                label="pelvis-mass path")
        for i in range(n_frames):
            c = cmap(norm(tk[i]))
            hip, sw, pel = pk["hip"][i], pk["swing"][i], pk["pelvis"][i]
            ax.plot([0.0, hip[0]], [0.0, hip[1]], color=c, lw=2.0)
            ax.plot([hip[0], sw[0]], [hip[1], sw[1]], color=c, lw=1.6, ls="--")
            ax.plot([hip[0] + d_lo - 0.03, hip[0] + d_hi + 0.03], [hip[1], hip[1]],
                    color=c, lw=0.8, alpha=0.6)
            ax.plot(*hip, "o", ms=4, color=c)
            ax.plot(*pel, "s", ms=7, mfc=c, mec="k", mew=0.5)
        ax.plot([], [], color="k", lw=2.0, label="stance leg")
        ax.plot([], [], color="k", lw=1.6, ls="--", label="swing leg")
        ax.plot([], [], "s", ms=7, mfc="w", mec="k", label="pelvis mass on rail")
        ax.set_aspect("equal")
        ax.set_xlim(*xlim)
        ax.set_xlabel("sagittal position x (m)")
        ax.set_ylabel("height z (m)")
        legend_above(ax, ncols=3)
        fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, shrink=0.8,
                     label="time in step t (s)")
        set_title(fig, title or f"Fig. 4d: {n_frames} frames of the TL = {gait.tl:.2f} m gait",
                  _gait_caption(gait))
        return save_figure(fig, path)


def sweep_table(source: Any) -> dict[str, np.ndarray]:
    """The solve-gait ``summary/`` table as 1-D arrays sorted by TL."""
    art = sources.load(source, "solve-gait", [f"summary/{k}" for k in SUMMARY])
    tl = np.ravel(art["summary/TL"]).astype(float)
    table = {}
    for key in list(SUMMARY) + ["strikes_valid"]:
        name = f"summary/{key}"
        if name not in art:
            continue
        col = np.ravel(art[name])
        if col.size != tl.size:
            raise InputError(f"has {col.size} rows but summary/TL has {tl.size}",
                             file=art.path, field=name)
        table[key] = col
    order = np.argsort(tl)
    out = {k: (v[order].astype(bool) if k in ("feasible", "strikes_valid") else
               v[order].astype(float)) for k, v in table.items()}
    out["_path"] = np.array(sources.short_path(art.path, 2))
    return out


def make_tl_sweep(source: Any, path: str | Path, title: str | None = None) -> Path:
    """TL sweep: step time t_f (s), peak |u1| (N m), peak |u2| (N), min F_N (N) against TL (m).

    Filled markers: feasible with physically valid strikes; open: feasible but
    a strike check fails; red crosses: infeasible.
    """
    tab = sweep_table(source)
    tl, feas = tab["TL"], tab["feasible"]
    valid = tab.get("strikes_valid", np.ones_like(feas)) & feas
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
                    label="feasible, strikes valid")
            ax.plot(tl[open_], y[open_], "o", ms=4, mfc="none", color=COLORS["stance"],
                    label="feasible, strike check fails")
            ax.plot(tl[~feas], y[~feas], "x", ms=5, color=COLORS["infeasible"], label="infeasible")
            ax.set_ylabel(label)
            if key == "min_FN":
                ax.axhline(0.0, color=COLORS["ground"], lw=0.8)
        for ax in axes[2:]:
            ax.set_xlabel("step length TL (m)")
        handles, labels = axes[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside lower center", ncols=3, frameon=False)
        set_title(fig, title or f"TL sweep: {int(feas.sum())} of {tl.size} step lengths feasible, "
                                f"{int(valid.sum())} with valid strikes",
                  f"{tab['_path']}; TL {tl.min():.2f} to {tl.max():.2f} m")
        return save_figure(fig, path)
