"""Gait figures: Fig. 4c (states and inputs of one gait), Fig. 4d (stick-figure frames)
and the TL sweep (step time, time scale, peak inputs, minimum normal force, the support
moment of level gaits and the tray-path deviation a TL without a gait would need), for
one solve-gait artifact or several side by side."""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from coretray_cli.errors import InputError
from coretray_cli.report import sources
from coretray_cli.report.style import (COLORS, PALETTE, legend_above, new_figure, save_figure, set_title,
                                       styled)
from coretray_cli.report.walker import Gait, gait_points, run_attrs, sample_step

#: Datasets of the solve-gait ``summary/`` table the sweep figure needs.
SUMMARY = ("TL", "feasible", "t_f", "peak_u1", "peak_u2", "min_FN")
#: Further summary columns drawn when the artifact has them.
SUMMARY_OPTIONAL = ("strikes_valid", "swing_valid", "valid", "time_scale", "s_0", "mount_offset",
                    "ps_deviation_needed", "elastic_verified", "support_moment_peak",
                    "support_moment_impulse", "active_constraints")
_FLAGS = ("feasible", "strikes_valid", "swing_valid", "valid", "elastic_verified")
#: What the rail drawn in Fig. 4d is, by pelvis model (MODEL.md §3a).
RAIL_LABELS = {"level": "rail, held level (externally supported)",
               "bisecting": "rail at half the inter-leg angle",
               "torso": "rail perpendicular to the torso"}
#: Marker of each artifact drawn in one TL sweep, in order.
MARKERS = ("o", "s", "^", "D")


# ------------------------------------------------------------------ labels
def pelvis_label(pelvis: str) -> str:
    """``bisecting pelvis``; ``level pelvis, externally supported`` (MODEL.md §3a)."""
    return f"{pelvis} pelvis" + (", externally supported" if pelvis == "level" else "")


def timing_label(run: dict) -> str:
    """How the step time and the ball's phase of the solve-gait ``run`` (its file attrs) were
    posed: ``t_f = T_c (the ball's round trip), s_0 free``."""
    parts = []
    st = run.get("step_time")
    K = int(run.get("steps_per_cycle", 1) or 1)
    if st == "cycle":
        parts.append("t_f = T_c (the ball's round trip)" if K == 1 else f"t_f = T_c / {K} (a stride per round trip)")
    elif st == "free":
        parts.append("t_f free" if run.get("ps") == "none" else "t_f free (re-timed)")
    elif isinstance(st, (int, float)) and not isinstance(st, bool):
        parts.append(f"t_f fixed at {st:.3g} s")
    if run.get("ps") == "none":
        parts.append("no tray (mass at the mount offset)")
    elif run.get("phase") == "free":
        parts.append("s_0 free")
    elif isinstance(run.get("phase"), (int, float)) and not isinstance(run.get("phase"), bool):
        parts.append(f"s_0 = {run['phase']:g}")
    return ", ".join(parts)


def run_label(run: dict) -> str:
    """Pelvis model and timing of a solve-gait run, for legends and titles."""
    timing = timing_label(run)
    return pelvis_label(str(run.get("pelvis", "level"))) + (f"; {timing}" if timing else "")


def _status(gait: Gait) -> str:
    if not gait.feasible:
        return "INFEASIBLE"
    return "passes every check" if gait.valid else "feasible, a check fails"


def _modes(run: dict) -> tuple[str, str]:
    """How t_f and s_0 were posed, as short words: ``("one round trip of the ball", "free")``."""
    st, K = run.get("step_time"), int(run.get("steps_per_cycle", 1) or 1)
    if st == "cycle":
        tf = "one round trip of the ball" if K == 1 else ("half" if K == 2 else f"1/{K} of") + " a round trip"
    elif st == "free":
        tf = "free"
    elif isinstance(st, (int, float)) and not isinstance(st, bool):
        tf = "fixed"
    else:
        tf = ""
    phase = run.get("phase")
    s0 = "free" if phase == "free" else "fixed" if isinstance(phase, (int, float)) else ""
    return tf, s0


def gait_numbers(gait: Gait) -> str:
    """t_f (s), the time scale T_c / (K t_f) and the ball's phase s_0 of a gait, each with
    how it was posed: ``t_f = 2.255 s (one round trip of the ball), time scale 1.00 (the ball's own
    clock), s_0 = 0.528 (free)``."""
    tf_mode, s0_mode = _modes(gait.run)
    out = [f"t_f = {gait.t_f:.3f} s" + (f" ({tf_mode})" if tf_mode else "")]
    scale = gait.number("time_scale")
    if not np.isfinite(scale):
        T_c = gait.run.get("ps_cycle_duration")
        if isinstance(T_c, (int, float)) and np.isfinite(T_c) and gait.t_f > 0 and gait.run.get("ps") != "none":
            scale = T_c / (gait.K * gait.t_f)
    if np.isfinite(scale):
        out.append(f"time scale {scale:.2f}" + (" (the ball's own clock)" if abs(scale - 1) < 1e-6
                                                 else f" (the ball {scale:.2f}x faster than it rolls)"))
    s0 = gait.number("s_0")
    if np.isfinite(s0):
        out.append(f"s_0 = {s0:.3f}" + (f" ({s0_mode})" if s0_mode else ""))
    return ", ".join(out)


def _gait_caption(gait: Gait) -> str:
    made = [f"biped '{gait.biped}'" if gait.biped else "",
            f"PS from {gait.ps_source}" if gait.ps_source else "",
            "no tray" if gait.run.get("ps") == "none" else ""]
    made = ", ".join(m for m in made if m)
    steps = f"; {gait.K} steps per cycle" if gait.K > 1 else ""
    elastic = ""
    if gait.elastic:
        tol = gait.number("ps_tolerance")
        need = gait.number("ps_deviation_needed")
        elastic = (f"; no gait on the tray's path: d_t within {1e3 * tol:.3g} mm of it "
                   f"(1.01 x ps_deviation_needed = {1e3 * need:.3g} mm)")
    return (f"{gait.source} [{gait.group}]" + (f" ({made})" if made else "") +
            f"; {gait_numbers(gait)}{steps}{elastic}; {_status(gait)}")


def _gait_title(what: str, gait: Gait) -> str:
    extra = ", ELASTIC ANSWER" if gait.elastic else ""
    return f"{what}, TL = {gait.tl:.2f} m gait: {pelvis_label(gait.pelvis)}{extra}"


# ------------------------------------------------------------------ Fig. 4c
def _u_time(gait: Gait) -> np.ndarray:
    """Times of the inputs: the samples, or interval starts for piecewise-constant u (one step)."""
    return gait.time if gait.u.shape[0] == gait.time.size else gait.time[:-1]


def _per_step(gait: Gait, t: np.ndarray, y: np.ndarray, n: int | None = None):
    """(t, y) pieces of each step of the cycle, so that no line joins pre- and post-strike."""
    if n is not None and n != gait.time.size:     # legacy piecewise-constant inputs: one step
        yield t, y
        return
    for k in range(gait.K):
        i = gait.step_index(k)
        yield t[i], y[i]


def fig4c_figure(gait: Gait, title: str | None = None) -> Figure:
    """Fig. 4c of ``gait`` under ``title`` (default: one naming the gait and how it was posed):
    leg (and torso) angles (rad), d_t with the tray's path d_t_des (m), hip
    torque(s) (N m), rail force u2 (N) and, for a level pelvis, the support moment tau_s
    (N m) against time over the stored cycle of steps."""
    t = gait.time - gait.time[0]
    tu = _u_time(gait) - gait.time[0]
    piecewise = gait.u.shape[0] != gait.time.size
    level = gait.support_moment is not None or gait.externally_supported
    nrows = 5 if level else 4
    names, units = gait.input_names, gait.input_units
    hip_cols = list(range(len(names) - 1))
    with styled():
        fig = new_figure((7.0, 6.4 + (1.3 if level else 0.0)))
        axes = fig.subplots(nrows, 1, sharex=True, height_ratios=[1.5] + [1] * (nrows - 1))
        ax_q, ax_d, ax_u1, ax_u2 = axes[:4]

        def plot(ax, y, n=None, **kw):
            label = kw.pop("label", None)
            for j, (tt, yy) in enumerate(_per_step(gait, tu if n is not None else t, y, n)):
                ax.plot(tt, yy, label=label if j == 0 else None, **kw)

        plot(ax_q, gait.x[:, 0], color=COLORS["stance"], label=r"$q_{st}$ stance leg", gid="q_st")
        plot(ax_q, gait.x[:, 1], color=COLORS["swing"], label=r"$q_{sw}$ swing leg", gid="q_sw")
        if gait.pelvis == "torso":
            plot(ax_q, gait.x[:, 2], color=PALETTE[3], label=r"$q_T$ torso", gid="q_T")
        ax_q.set_ylabel("angle from\nvertical (rad)")
        legend_above(ax_q, ncols=3)
        plot(ax_d, gait.d_t, color=COLORS["pelvis"], label=r"$d_t$", gid="d_t")
        if gait.d_t_des is not None:
            plot(ax_d, gait.d_t_des, color=COLORS["fit"], lw=1.0, ls="--",
                 label=r"tray's path $d_{t,des}$ = offset + PS($s$)", gid="d_des")
            tol = gait.number("ps_tolerance")
            if gait.elastic and np.isfinite(tol):
                for tt, dd in _per_step(gait, t, gait.d_t_des):
                    ax_d.fill_between(tt, dd - tol, dd + tol, color=COLORS["fit"], alpha=0.12, lw=0)
            ax_d.legend(loc="best", fontsize=7.5)
        ax_d.set_ylabel("pelvis mass\n$d_t$ (m)")
        kw = {"drawstyle": "steps-post"} if piecewise else {}
        n_u = gait.u.shape[0]
        hip_colors = [COLORS["fit"]] if len(hip_cols) == 1 else [COLORS["stance"], COLORS["swing"]]
        hip_labels = {"u1": r"$u_1$ between the legs", "u_st": r"$u_{st}$ torso to stance leg",
                      "u_sw": r"$u_{sw}$ torso to swing leg"}
        for j, c in zip(hip_cols, hip_colors):
            plot(ax_u1, gait.u[:, j], n=n_u, color=c, label=hip_labels.get(names[j], names[j]), gid=names[j], **kw)
        if len(hip_cols) > 1:
            ax_u1.legend(loc="best", fontsize=7.5, ncols=2)
        ax_u1.set_ylabel(f"hip torque\n({units[0]})")
        plot(ax_u2, gait.u[:, -1], n=n_u, color=COLORS["fit"], gid=names[-1], **kw)
        ax_u2.set_ylabel(f"rail force\n$u_2$ ({units[-1]})")
        if level:
            ax_s = axes[4]
            if gait.support_moment is not None:
                plot(ax_s, gait.support_moment, color=COLORS["infeasible"],
                     label=r"$\tau_s = M_t d_t (g + \ddot y_{hip})$", gid="support_moment")
                ax_s.legend(loc="best", fontsize=7.5)
            else:
                ax_s.text(0.5, 0.5, "support moment not recorded in this artifact", ha="center",
                          va="center", transform=ax_s.transAxes, fontsize=8)
            ax_s.axhline(0.0, color=COLORS["ground"], lw=0.8)
            ax_s.set_ylabel("external support\nmoment (N m)")
        for k in range(1, gait.K):                    # the strike between the steps of a stride
            tb = t[gait.step_index(k)[0]]
            for ax in axes:
                ax.axvline(tb, color=COLORS["ground"], lw=0.8, ls=":")
            ax_q.text(tb, 1.0, f" strike: step {k + 1}", transform=ax_q.get_xaxis_transform(),
                      fontsize=7.5, va="top", color="0.35")
        axes[-1].set_xlabel("time in step t (s)" if gait.K == 1 else f"time in the {gait.K}-step cycle t (s)")
        fig.align_ylabels(axes)
        set_title(fig, title or _gait_title("Fig. 4c: angles, pelvis mass and inputs", gait),
                  _gait_caption(gait))
        return fig


def make_fig4c(gait: Gait, path: str | Path, title: str | None = None) -> Path:
    """Write :func:`fig4c_figure` of ``gait`` under ``title`` to ``path`` (PNG)."""
    with styled():
        return save_figure(fig4c_figure(gait, title), path)


# ------------------------------------------------------------------ Fig. 4d
def frame_states(gait: Gait, n_frames: int) -> list[tuple[int, float, np.ndarray]]:
    """``(step k, time in step (s), x row)`` of the Fig. 4d frames of ``gait``:
    ``ceil(n_frames / K)`` evenly spaced over each stored step, its start and its strike included."""
    per = max(2, int(np.ceil(n_frames / gait.K)))
    out = []
    for k in range(gait.K):
        tf = gait.step_duration(k)
        tk = np.linspace(0.0, tf, per)
        q = sample_step(gait, k, tk)
        out.extend((k, float(tk[i]), q[i]) for i in range(per))
    return out


def _rail_span(gait: Gait) -> tuple[float, float]:
    """Rail drawn from d_t's smallest to largest value, 3 cm beyond each (m)."""
    return float(np.min(gait.d_t)) - 0.03, float(np.max(gait.d_t)) + 0.03


def _extent(gait: Gait) -> tuple[tuple[float, float], tuple[float, float]]:
    """x and y limits (m) holding every point of every stored sample, each step in its own frame."""
    p = gait_points(gait, gait.x)
    lo, hi = _rail_span(gait)
    pts = [p["stance"], p["swing"], p["hip"], p["pelvis"], p["hip"] + lo * p["rail"],
           p["hip"] + hi * p["rail"]]
    if "torso" in p:
        pts.append(p["torso"])
    allp = np.vstack(pts)
    m = 0.08 * gait.r
    xlim = (float(allp[:, 0].min()) - m, float(allp[:, 0].max()) + m)
    ground = -np.tan(gait.gamma) * np.array(xlim)
    ylim = (min(float(allp[:, 1].min()), float(ground.min()), 0.0) - m, float(allp[:, 1].max()) + m)
    return xlim, ylim


def _draw_stick_frame(ax, gait: Gait, frame: tuple[int, float, np.ndarray], full: dict, gx: np.ndarray,
                rail_span: tuple[float, float], torso_color) -> None:
    """One Fig. 4d ``frame`` (step k, time, x row) of ``gait`` on ``ax``: ground over ``gx``, the
    step's dotted paths from ``full``, the rail over ``rail_span``, torso (``torso_color``), legs, masses."""
    k, tk, xk = frame
    lo, hi = rail_span
    p = {key: v[0] for key, v in gait_points(gait, xk[None, :]).items()}
    hip, sw, pel, e = p["hip"], p["swing"], p["pelvis"], p["rail"]
    idx = gait.step_index(k)
    ax.plot(gx, -np.tan(gait.gamma) * gx, color=COLORS["ground"], lw=2.0, gid="ground")
    ax.plot(*full["hip"][idx].T, color="0.5", lw=0.7, ls=":")
    ax.plot(*full["pelvis"][idx].T, color=COLORS["pelvis"], lw=0.8, ls=":")
    rail = np.array([hip + lo * e, hip + hi * e])
    ax.plot(*rail.T, color="0.3", lw=1.0, gid="rail")
    if "torso" in p:
        ax.plot([hip[0], p["torso"][0]], [hip[1], p["torso"][1]], color=torso_color, lw=2.2,
                solid_capstyle="round", gid="torso")
        ax.plot(*p["torso"], "o", ms=6, mfc=torso_color, mec="k", mew=0.6)
    ax.plot([p["stance"][0], hip[0]], [p["stance"][1], hip[1]], color=COLORS["stance"], lw=2.2,
            solid_capstyle="round", gid="stance_leg")
    ax.plot([hip[0], sw[0]], [hip[1], sw[1]], color=COLORS["swing"], lw=2.2,
            solid_capstyle="round", gid="swing_leg")
    if gait.a is not None:           # leg point masses at distance a from each foot
        f = gait.a / gait.r
        for foot, col in ((p["stance"], COLORS["stance"]), (sw, COLORS["swing"])):
            ax.plot(foot[0] + f * (hip[0] - foot[0]), foot[1] + f * (hip[1] - foot[1]),
                    "o", ms=4, mfc="w", mec=col, mew=1.2)
    ax.plot(*hip, "o", ms=5, color="k", gid="hip")
    ax.plot(*pel, "s", ms=8, mfc=COLORS["pelvis"], mec="k", mew=0.6, gid="pelvis")
    strike = " strike" if np.isclose(tk, gait.step_duration(k)) else ""
    ax.set_title(f"t = {tk:.2f} s{strike}", fontsize=8.5)
    ax.set_aspect("equal")
    ax.grid(False)


def _fig4d_key(gait: Gait, torso_color) -> tuple[tuple, tuple]:
    """(handles, labels) of the Fig. 4d key of ``gait``: legs, hip, pelvis mass, rail, leg
    masses and the torso (``torso_color``)."""
    key = [(Line2D([], [], color=COLORS["stance"], lw=2.2), "stance leg"),
           (Line2D([], [], color=COLORS["swing"], lw=2.2), "swing leg"),
           (Line2D([], [], ls="none", marker="o", ms=5, color="k"), "hip"),
           (Line2D([], [], ls="none", marker="s", ms=7, mfc=COLORS["pelvis"], mec="k", mew=0.6),
            "pelvis mass"),
           (Line2D([], [], color="0.3", lw=1.0), RAIL_LABELS[gait.pelvis])]
    if gait.a is not None:
        key.append((Line2D([], [], ls="none", marker="o", ms=4, mfc="w", mec="0.3", mew=1.2),
                    f"leg masses (a = {gait.a:g} m from the foot)"))
    if gait.pelvis == "torso":
        key.append((Line2D([], [], color=torso_color, lw=2.2, marker="o", mfc=torso_color, mec="k"),
                    f"torso to its centre of mass (l_T = {gait.l_T:g} m)"))
    handles, labels = zip(*key)
    return handles, labels


def fig4d_figure(gait: Gait, n_frames: int | None = None, title: str | None = None) -> Figure:
    """Fig. 4d of ``gait`` under ``title``: ``n_frames`` stick-figure frames over the stored cycle,
    one panel each.

    Each step is drawn on its own stance foot at x = 0. Stance leg blue, swing leg
    orange (leg point masses at distance a from each foot when the config records a),
    the hip, the pelvis mass (square) on its rail through the hip in the rail's
    direction (level, at half the inter-leg angle, or perpendicular to the torso),
    the torso link to its centre of mass, and the ground line; the step's hip and
    pelvis-mass paths are drawn dotted. ``n_frames`` defaults to 8 for one step (2 rows)
    and 4 per step for longer cycles (a row per step).
    """
    if n_frames is None:
        n_frames = 8 if gait.K == 1 else 4 * gait.K
    if n_frames < 2:
        raise ValueError("n_frames must be >= 2")
    frames = frame_states(gait, n_frames)
    n = len(frames)
    xlim, ylim = _extent(gait)
    span = _rail_span(gait)
    full = gait_points(gait, gait.x)
    nrows = 2 if gait.K == 1 else gait.K                        # a stride: one row per step
    ncols = int(np.ceil(n / nrows))
    panel_w = 6.6 / ncols                                        # in, panels share the width
    panel_h = panel_w * (ylim[1] - ylim[0]) / (xlim[1] - xlim[0])
    caption_lines = len(textwrap.wrap(_gait_caption(gait), 96)) + 1
    height = nrows * (panel_h + 0.3) + 0.2 * caption_lines + 1.3   # + titles, labels and legend
    torso_color = PALETTE[3]
    with styled():
        fig = new_figure((7.5, round(float(np.clip(height, 3.5, 10.0)), 2)))
        axes = fig.subplots(nrows, ncols, sharex=True, sharey=True, squeeze=False).ravel()
        gx = np.array(xlim)
        for i, ax in enumerate(axes):
            if i >= n:
                ax.set_visible(False)
                continue
            _draw_stick_frame(ax, gait, frames[i], full, gx, span, torso_color)
        axes[0].set_xlim(*xlim)
        axes[0].set_ylim(*ylim)
        for ax in axes[(nrows - 1) * ncols:]:
            ax.set_xlabel("x from stance foot (m)" if ncols <= 4 else "x (m)")
        for row, ax in enumerate(axes[::ncols]):
            ax.set_ylabel("z (m)" if gait.K == 1 else f"step {row + 1}\nz (m)")
        handles, labels = _fig4d_key(gait, torso_color)
        fig.legend(handles, labels, loc="outside lower center", ncols=3, frameon=False, fontsize=7.5)
        set_title(fig, title or _gait_title(f"Fig. 4d: {n} frames", gait), _gait_caption(gait))
        return fig


def make_fig4d(gait: Gait, path: str | Path, n_frames: int | None = None,
               title: str | None = None) -> Path:
    """Write :func:`fig4d_figure` of ``gait`` (``n_frames`` frames, ``title``) to ``path`` (PNG)."""
    with styled():
        return save_figure(fig4d_figure(gait, n_frames, title), path)


# ------------------------------------------------------------------ TL sweep
def sweep_table(source: Any) -> dict[str, Any]:
    """The ``summary/`` table of the solve-gait artifact ``source`` as 1-D arrays sorted by TL,
    plus ``_path`` (the file, short) and ``_run`` (its pelvis model and timing attrs)."""
    art = sources.load(source, "solve-gait", [f"summary/{k}" for k in SUMMARY])
    tl = np.ravel(art["summary/TL"]).astype(float)
    table = {}
    for key in SUMMARY + SUMMARY_OPTIONAL:
        name = f"summary/{key}"
        if name not in art:
            continue
        col = np.ravel(art[name])
        if col.size != tl.size:
            raise InputError(f"has {col.size} rows but summary/TL has {tl.size}",
                             file=art.path, field=name)
        table[key] = col
    order = np.argsort(tl)
    out: dict[str, Any] = {}
    for k, v in table.items():
        v = v[order]
        if k in _FLAGS:
            out[k] = v.astype(bool)
        elif k == "active_constraints":
            out[k] = np.array([str(s) for s in v], dtype=object)
        else:
            try:
                out[k] = v.astype(float)
            except (TypeError, ValueError):
                raise InputError("expected numbers", file=art.path, field=f"summary/{k}") from None
    if "valid" not in out:          # before the combined flag: feasible, valid strikes and swing
        out["valid"] = out["feasible"] & out.get("strikes_valid", np.ones_like(out["feasible"])) \
            & out.get("swing_valid", np.ones_like(out["feasible"]))
    out["_path"] = np.array(sources.short_path(art.path, 2))
    out["_run"] = run_attrs(art)
    return out


def _readable_ylim(ax, y: np.ndarray) -> None:
    """No offset notation, and at least +-5 % of the values' size shown (flat curves stay flat)."""
    ax.ticklabel_format(axis="y", useOffset=False)
    y = y[np.isfinite(y)]
    if y.size == 0:
        return
    lo, hi = float(y.min()), float(y.max())
    half = max(0.5 * (hi - lo), 0.05 * max(abs(lo), abs(hi)), 1e-9)
    mid = 0.5 * (lo + hi)
    ax.set_ylim(mid - 1.15 * half, mid + 1.15 * half)


def _include_zero(ax) -> None:
    lo, hi = ax.get_ylim()
    ax.set_ylim(min(lo, -0.05 * abs(hi)), max(hi, 0.05 * abs(lo)))


def _counts(tab: dict) -> str:
    n = tab["TL"].size
    valid = int(tab["valid"].sum())
    dev = tab.get("ps_deviation_needed", np.full(n, np.nan))
    elastic = int((~tab["valid"] & np.isfinite(dev)).sum())
    return f"{valid}/{n} checked gaits" + (f", {elastic} elastic answer{'s' * (elastic != 1)}" if elastic else "")


def _sweep_panels(tabs: list[dict]) -> list[tuple[str, str]]:
    """(summary key, y label) of each TL sweep panel of the tables ``tabs``, in order."""
    panels = [("t_f", "step time $t_f$ (s)"),
              ("time_scale", "time scale $T_c / (K t_f)$"),
              ("peak_u1", "peak hip torque (N m)"),
              ("peak_u2", r"peak rail force $|u_2|$ (N)"),
              ("min_FN", r"min $F_N$ (N)")]
    if any(t["_run"].get("pelvis") == "level" for t in tabs):
        panels.append(("support_moment_peak", "peak support\nmoment, level (N m)"))
    panels.append(("ps_deviation_needed", "PS deviation needed\nwithout a gait (mm)"))
    return panels


def _sweep_mosaic(keys: list[str]) -> list[list[str]]:
    """The panel ``keys`` two to a row; a last panel alone spans the width."""
    mosaic = [keys[i:i + 2] for i in range(0, len(keys), 2)]
    if len(mosaic[-1]) == 1:
        mosaic[-1] = mosaic[-1] * 2                          # the last panel spans the width
    return mosaic


def _plot_sweep_values(axd: dict, keys: list[str], tab: dict, i: int, shown: dict) -> None:
    """The ``i``-th table ``tab`` in the panels ``keys`` of ``axd`` but the PS deviation one,
    with its round trip T_c / K on t_f; the values drawn are added to ``shown``."""
    col, mk = PALETTE[i % len(PALETTE)], MARKERS[i % len(MARKERS)]
    tl, feas, valid = tab["TL"], tab["feasible"], tab["valid"]
    open_ = feas & ~valid
    K = int(tab["_run"].get("steps_per_cycle", 1) or 1)
    for key in keys:
        ax = axd[key]
        if key == "ps_deviation_needed":
            continue
        if key not in tab:
            continue
        y = tab[key]
        if key == "support_moment_peak" and tab["_run"].get("pelvis") != "level":
            continue
        ax.plot(tl[feas], y[feas], color=col, lw=0.8, alpha=0.6)
        ax.plot(tl[valid], y[valid], mk, ms=3.5, color=col)
        ax.plot(tl[open_], y[open_], mk, ms=4, mfc="none", color=col)
        if (~feas).any():   # an empty unclipped artist on an axis transform breaks the layout
            ax.plot(tl[~feas], np.full(int((~feas).sum()), 0.03 + 0.06 * i), "x", ms=5,
                    color=col, transform=ax.get_xaxis_transform(), clip_on=False)
        shown[key].append(y[feas])
    T_c = tab["_run"].get("ps_cycle_duration")
    if isinstance(T_c, (int, float)) and np.isfinite(T_c) and T_c > 0:
        axd["t_f"].axhline(T_c / K, color=col, lw=0.8, ls="--")
        shown["t_f"].append(np.array([T_c / K]))


def _plot_sweep_deviation(ax, tab: dict, i: int, shown: dict) -> None:
    """ps_deviation_needed (mm) of the ``i``-th table ``tab`` on ``ax`` (0 at a checked gait,
    crosses where there is neither); the values drawn are added to ``shown``."""
    col, mk = PALETTE[i % len(PALETTE)], MARKERS[i % len(MARKERS)]
    tl, valid = tab["TL"], tab["valid"]
    dev = 1e3 * tab.get("ps_deviation_needed", np.full(tl.size, np.nan))
    verified = tab.get("elastic_verified", np.zeros(tl.size, bool))
    has = ~valid & np.isfinite(dev)
    ax.plot(tl[valid], np.zeros(int(valid.sum())), mk, ms=2.5, color=col, alpha=0.5)
    ax.plot(tl[has & verified], dev[has & verified], mk, ms=5, color=col, gid=f"elastic_verified_{i}")
    ax.plot(tl[has & ~verified], dev[has & ~verified], mk, ms=5, mfc="none", color=col,
            gid=f"elastic_unverified_{i}")
    none = ~valid & ~np.isfinite(dev)
    if none.any():
        ax.plot(tl[none], np.full(int(none.sum()), 0.03 + 0.06 * i), "x", ms=5, color=col,
                transform=ax.get_xaxis_transform(), clip_on=False)
    shown["ps_deviation_needed"].append(np.concatenate([dev[has], [0.0]]))


def _note(ax, text: str) -> None:
    """Grey ``text`` across the middle of ``ax``."""
    ax.text(0.5, 0.6, text, ha="center", transform=ax.transAxes, fontsize=8, color="0.35")


def _finish_sweep_panels(axd: dict, panels: list[tuple[str, str]], shown: dict, tabs: list[dict]) -> None:
    """Y labels, limits around the ``shown`` values, zero and unit lines, and notes of empty
    panels for the ``panels`` of ``axd`` drawn from the tables ``tabs``."""
    any_gait = any(t["feasible"].any() for t in tabs)
    no_tray = all(t["_run"].get("ps") == "none" for t in tabs)
    for key, label in panels:
        ax = axd[key]
        ax.set_ylabel(label)
        vals = np.concatenate(shown[key]) if shown[key] else np.zeros(0)
        _readable_ylim(ax, vals)
        if key in ("min_FN", "support_moment_peak", "ps_deviation_needed"):
            ax.axhline(0.0, color=COLORS["ground"], lw=0.8)
            _include_zero(ax)
        if key == "time_scale":
            ax.axhline(1.0, color=COLORS["ground"], lw=0.8)
        if key == "ps_deviation_needed":
            top = float(np.nanmax(vals)) if vals.size and np.isfinite(vals).any() else 0.0
            if top > 0:
                ax.set_ylim(-0.06 * top, 1.15 * top)
            else:
                ax.set_ylim(-0.5, 5.0)
                if all(t["valid"].all() for t in tabs):
                    _note(ax, "every step length has a gait on the tray's path")
                else:
                    _note(ax, "no tray: no path to deviate from" if no_tray else "no elastic answer found")
        elif not any_gait:
            _note(ax, "no gait at any step length")
        elif not np.isfinite(vals).any():
            _note(ax, "no tray: the ball has no clock" if key == "time_scale" and no_tray else "not recorded")


def _label_sweep_x(axd: dict, mosaic: list[list[str]]) -> None:
    """TL labels under the bottom row of ``mosaic`` in ``axd``, tick labels above a spanning panel."""
    for row in mosaic[-1:]:
        for key in set(row):
            axd[key].set_xlabel("step length TL (m)")
    if len(mosaic) > 1 and len(set(mosaic[-1])) == 1:      # the row above the spanning panel
        for key in mosaic[-2]:
            axd[key].tick_params(labelbottom=True)


def _sweep_legends(bottom, tabs: list[dict]) -> None:
    """On the subfigure ``bottom``: the artifacts ``tabs`` (colour, marker, counts), then the marker key."""
    handles, labels = [], []
    for i, tab in enumerate(tabs):
        col, mk = PALETTE[i % len(PALETTE)], MARKERS[i % len(MARKERS)]
        handles.append(Line2D([], [], ls="none", marker=mk, ms=5, color=col))
        labels.append(f"{run_label(tab['_run'])} ({tab['_path']}: {_counts(tab)})")
    grey = "0.35"
    handles += [Line2D([], [], ls="none", marker="o", ms=4, color=grey),
                Line2D([], [], ls="none", marker="o", ms=4, mfc="none", color=grey),
                Line2D([], [], ls="none", marker="x", ms=5, color=grey),
                Line2D([], [], color=grey, lw=0.8, ls="--")]
    labels += ["gait passes every check (elastic: verified at 1.01 x)", "a check fails (elastic: not verified)",
               "no gait (see the PS deviation panel)", "the ball's round trip T_c / K"]
    bottom.legend(handles[:len(tabs)], labels[:len(tabs)], loc="upper center", ncols=1,
                  frameon=False, fontsize=7.5, borderaxespad=0.1)
    bottom.legend(handles[len(tabs):], labels[len(tabs):], loc="lower center", ncols=2,
                  frameon=False, fontsize=7.5, borderaxespad=0.1)


def _set_sweep_title(fig, tabs: list[dict], title: str | None) -> None:
    """``title`` (default: the counts of each table in ``tabs``) and the TL range and files on ``fig``."""
    tl_all = np.concatenate([t["TL"] for t in tabs])
    if title is None:
        title = "TL sweep: " + "; ".join(
            f"{t['_run'].get('pelvis', 'level')}"
            + (" (externally supported)" if t["_run"].get("pelvis", "level") == "level" else "")
            + f": {_counts(t)}" for t in tabs)
    set_title(fig, title, f"TL {tl_all.min():.2f} to {tl_all.max():.2f} m; "
                          + ", ".join(str(t["_path"]) for t in tabs))


def tl_sweep_figure(source: Any | Sequence[Any], title: str | None = None) -> Figure:
    """TL sweep of ``source``, one or several solve-gait artifacts (each its own colour and
    marker), under ``title`` (default: the counts of each).

    Panels against TL (m): step time t_f (s) with the ball's round trip T_c / K; the time
    scale T_c / (K t_f) (1: the ball's own clock); peak hip torque (N m); peak rail force
    |u2| (N); min F_N (N); for level gaits the peak external support moment (N m); and
    ``ps_deviation_needed`` (mm) of the TLs without a gait (0 where there is one).
    Filled markers: a gait passing every check; open: feasible but a check fails; crosses
    along the TL axis: no gait (their last iterate means nothing, so no value is drawn).
    """
    items = list(source) if isinstance(source, (list, tuple)) else [source]
    if not items:
        raise ValueError("make_tl_sweep needs at least one solve-gait artifact")
    tabs = [sweep_table(s) for s in items]
    panels = _sweep_panels(tabs)
    keys = [k for k, _ in panels]
    mosaic = _sweep_mosaic(keys)
    nrows = len(mosaic)
    with styled():
        legend_h = 0.2 * len(tabs) + 0.55                           # in: the artifacts, then the key
        fig = new_figure((7.0, 1.75 * nrows + 1.3 + legend_h))
        top, bottom = fig.subfigures(2, 1, height_ratios=[1.75 * nrows + 1.3, legend_h])
        axd = top.subplot_mosaic(mosaic, sharex=True)
        shown: dict[str, list] = {k: [] for k in keys}
        for i, tab in enumerate(tabs):
            _plot_sweep_values(axd, keys, tab, i, shown)
            _plot_sweep_deviation(axd["ps_deviation_needed"], tab, i, shown)
        _finish_sweep_panels(axd, panels, shown, tabs)
        _label_sweep_x(axd, mosaic)
        _sweep_legends(bottom, tabs)
        _set_sweep_title(fig, tabs, title)
        return fig


def make_tl_sweep(source: Any | Sequence[Any], path: str | Path, title: str | None = None) -> Path:
    """Write :func:`tl_sweep_figure` of ``source`` (one or several solve-gait artifacts) under
    ``title`` to ``path`` (PNG)."""
    with styled():
        return save_figure(tl_sweep_figure(source, title), path)
