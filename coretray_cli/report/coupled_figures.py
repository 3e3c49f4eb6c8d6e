"""Figures of the coupled walker: a gait with its tray and ball, the tilt motor against its limits, a design's bench run.

* :func:`make_coupled_gait`: walker frames with the tray and the ball over one step, theta(t)
  and phi(t) (deg), the hip and tilt torques (N m), and the tilt motor's torque-speed path at
  its shaft against its limits (peak and rated torque, the supply's torque-speed lines);
* :func:`make_coupled_sweep`: the coupled TL sweep (t_f, the hip's and the tilt motor's
  torques, validity or the elastic answer);
* :func:`make_design_row`: one row of a design: the ball on the walker against the designed
  tilt played on the fixed bench, the tilt profile, and the hip's effort against the template
  tray's and the ball locked at the hip.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from coretray_cli.errors import InputError, NoSolutionError
from coretray_cli.report import sources
from coretray_cli.report.style import COLORS, legend_above, new_figure, save_figure, set_title, styled
from coretray_cli.report.walker import gait_groups


def is_coupled(art) -> bool:
    """True if ``art`` is a ``solve-gait --tray`` artifact."""
    value = art.attrs.get("coupled")
    return bool(value) if not isinstance(value, str) else value.lower() in ("1", "true")


def _config(art) -> tuple[dict, dict]:
    cfg = art.config if isinstance(art.config, dict) else {}
    biped = cfg.get("biped") if isinstance(cfg.get("biped"), dict) else {}
    tray = cfg.get("tray") if isinstance(cfg.get("tray"), dict) else {}
    return biped, tray


def load_coupled(source: Any, tl: float) -> dict:
    """The coupled gait nearest ``tl`` (m) of a ``solve-gait --tray`` artifact ``source``, as arrays (SI)."""
    art = sources.load(source, "solve-gait")
    if not is_coupled(art):
        raise InputError("not a coupled gait (solve-gait --tray) artifact", file=art.path, field="coupled")
    groups = gait_groups(art)
    feasible = [v for v, g in groups.items() if art.group_attrs[g].get("feasible") in (1, True, "1", "true")]
    if not feasible:
        raise NoSolutionError("no feasible coupled gait in this artifact", file=art.path, field="gaits")
    chosen = min(feasible, key=lambda v: (abs(v - tl), v))
    g = groups[chosen]
    out = {k: np.asarray(art[f"{g}/{k}"], float) for k in ("time", "x", "u", "theta", "phi", "tilt_torque",
                                                            "motor_torque", "motor_speed", "ball_position")}
    out.update(tl=chosen, attrs=dict(art.group_attrs[g]), file_attrs=dict(art.attrs), path=art.path)
    out["biped"], out["tray"] = _config(art)
    return out


def _pelvis_angle(model: str, x: np.ndarray) -> np.ndarray:
    if model == "bisecting":
        return 0.5 * (x[:, 0] + x[:, 1])
    if model == "torso":
        return x[:, 2]
    return np.zeros(len(x))


def _draw_frame(ax, q_st, q_sw, psi, ball, r, mount, R, R_B, alpha, color) -> None:
    hip = np.array([r * np.sin(q_st), r * np.cos(q_st)])
    foot = hip - r * np.array([np.sin(q_sw), np.cos(q_sw)])
    ax.plot([0, hip[0]], [0, hip[1]], color=COLORS["stance"], alpha=alpha, lw=1.6)
    ax.plot([hip[0], foot[0]], [hip[1], foot[1]], color=COLORS["swing"], alpha=alpha, lw=1.6)
    e = np.array([np.cos(psi), -np.sin(psi)])
    ends = [hip + (mount - R) * e, hip + (mount + R) * e]
    ax.plot([ends[0][0], ends[1][0]], [ends[0][1], ends[1][1]], color=COLORS["pelvis"], alpha=alpha, lw=3)
    ax.add_patch(_circle((ball[0], ball[2]), R_B, color, alpha))


def _circle(c, radius, color, alpha):
    from matplotlib.patches import Circle
    return Circle(c, radius, facecolor=color, edgecolor="none", alpha=alpha)


def _motor_envelope(ax, motor: dict) -> None:
    """The motor's limits in its torque-speed plane (N m at the shaft, rad/s)."""
    kt, R, w0 = motor["torque_constant"], motor["winding_resistance"], motor["no_load_speed"]
    tp, tr = motor["peak_torque"], motor["rated_torque"]
    V = kt * w0
    w = np.linspace(-1.1 * w0, 1.1 * w0, 200)
    for sign in (1, -1):
        tau_v = (sign * V - kt * w) * kt / R                 # |R i + k_t w| = V
        ax.plot(w, tau_v, color=COLORS["ground"], lw=1, ls="-", label="supply voltage" if sign > 0 else None)
        ax.axhline(sign * tp, color=COLORS["infeasible"], lw=1, label="peak torque" if sign > 0 else None)
        ax.axhline(sign * tr, color=COLORS["infeasible"], lw=1, ls="--", label="rated torque" if sign > 0 else None)
        ax.axvline(sign * w0, color=COLORS["ground"], lw=1, ls=":", label="no-load speed" if sign > 0 else None)
    ax.set_ylim(-1.25 * tp, 1.25 * tp)
    ax.set_xlim(-1.15 * w0, 1.15 * w0)


def make_coupled_gait(source: Any, path: str | Path, tl: float = 0.3, n_frames: int = 7) -> Path:
    """Frames (``n_frames``), theta/phi, torques and the motor's torque-speed path of the coupled gait
    nearest ``tl`` (m) of ``source``, saved to ``path``."""
    gait = load_coupled(source, tl)
    biped, tray = gait["biped"], gait["tray"]
    r = float(biped.get("r", 1.0))
    model = str(gait["file_attrs"].get("pelvis", "bisecting"))
    mount = float(gait["attrs"].get("tray_mount", gait["file_attrs"].get("mount_offset", 0.2)))
    R = float(gait["attrs"].get("tray_R", tray.get("tray", {}).get("R", 0.2)))
    R_B = float(tray.get("ball", {}).get("radius", 0.057))
    t, x, u = gait["time"], gait["x"], gait["u"]
    psi = _pelvis_angle(model, x)
    with styled():
        fig = new_figure((9.0, 6.4))
        axs = fig.subplots(2, 2)
        ax = axs[0, 0]
        idx = np.linspace(0, len(t) - 1, n_frames).round().astype(int)
        for j, i in enumerate(idx):
            a = 0.25 + 0.75 * j / max(n_frames - 1, 1)
            _draw_frame(ax, x[i, 0], x[i, 1], psi[i], gait["ball_position"][i], r, mount, R, R_B, a, COLORS["fit"])
        ax.axhline(0, color=COLORS["ground"], lw=1)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("height (m)")
        ax.set_title(f"one step, t = 0 .. {t[-1]:.2f} s (later frames darker); tray green, ball black")
        ax = axs[0, 1]
        ax.plot(t, np.degrees(gait["theta"]), label=r"$\theta$ (ball along the tray)")
        ax.plot(t, np.degrees(gait["phi"]), label=r"$\phi$ (tilt)")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("deg")
        legend_above(ax)
        ax = axs[1, 0]
        names = ["u1"] if u.shape[1] == 2 else ["u_st", "u_sw"]
        for j, n in enumerate(names):
            ax.plot(t, u[:, j], label=f"hip {n}")
        ax.plot(t, gait["tilt_torque"], label=r"tilt $\tau$ at the tray")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("N m")
        legend_above(ax, ncols=3)
        ax = axs[1, 1]
        motor = tray.get("motor") or {}
        if motor:
            _motor_envelope(ax, motor)
        ax.plot(gait["motor_speed"], gait["motor_torque"], color=COLORS["selected"], lw=1.8, label="the gait")
        ax.set_xlabel("motor speed (rad/s)")
        ax.set_ylabel("motor torque (N m)")
        legend_above(ax, ncols=3)
        a = gait["attrs"]
        set_title(fig, f"Coupled gait, TL = {gait['tl']:.3f} m, t_f = {float(a.get('t_f', t[-1])):.3f} s, pelvis "
                       f"{model}, hip {gait['file_attrs'].get('hip_torque', 'bounded')}",
                  f"{sources.short_path(gait['path'], 2)}; tilt RMS {float(a.get('motor_rms_torque', np.nan)):.2f} "
                  f"N m, peak speed {float(a.get('motor_peak_tilt_rate', np.nan)):.2f} rad/s, mean electrical "
                  f"power {float(a.get('motor_mean_power_drawn', np.nan)):.2f} W")
        return save_figure(fig, path)


def make_coupled_sweep(source: Any, path: str | Path) -> Path:
    """The coupled TL sweep of ``source``: step time, peak hip torque, RMS tilt torque (with the rated
    one), validity; saved to ``path``."""
    art = sources.load(source, "solve-gait")
    if not is_coupled(art):
        raise InputError("not a coupled gait (solve-gait --tray) artifact", file=art.path, field="coupled")
    col = {k: np.asarray(art[f"summary/{k}"]) for k in ("TL", "valid", "t_f", "peak_hip_torque", "rms_tilt_torque",
                                                       "elastic_value")}
    ok = col["valid"].astype(bool)
    with styled():
        fig = new_figure((8.0, 4.6))
        axs = fig.subplots(1, 3)
        for ax, key, label in zip(axs, ("t_f", "peak_hip_torque", "rms_tilt_torque"),
                                  ("t_f (s)", "|u_hip| max (N m)", "tilt torque RMS (N m)")):
            ax.plot(col["TL"][ok], col[key][ok], "o-", label="checked gait")
            if (~ok).any():
                ax.plot(col["TL"][~ok], col[key][~ok], "x", color=COLORS["infeasible"], label="no checked gait")
            ax.set_xlabel("TL (m)")
            ax.set_ylabel(label)
        rated = art.attrs.get("motor_rated_tray_torque")
        if isinstance(rated, (int, float)):
            axs[2].axhline(float(rated), color=COLORS["infeasible"], ls="--", lw=1, label="rated")
        legend_above(axs[0], ncols=1)
        legend_above(axs[2], ncols=1)
        set_title(fig, f"Coupled TL sweep: {int(ok.sum())}/{ok.size} step lengths with a checked gait",
                  f"{sources.short_path(art.path, 2)}; tray {art.attrs.get('tray_name', '')}, pelvis "
                  f"{art.attrs.get('pelvis', '')}, hip {art.attrs.get('hip_torque', '')}, objective "
                  f"{art.attrs.get('objective', '')}")
        return save_figure(fig, path)


def make_design_row(source: Any, row: str, path: str | Path) -> Path:
    """Design ``row`` of the design artifact ``source``: the ball on the walker against the bench run,
    the tilt profile, the hip efforts; saved to ``path``."""
    art = sources.load(source, "design")
    g = f"rows/{row}"
    need = [f"{g}/time", f"{g}/theta", f"{g}/tilt_profile/time", f"{g}/tilt_profile/phi"]
    for name in need:
        if name not in art:
            raise InputError("required dataset is missing (no designed gait in this row?)", file=art.path, field=name)
    t, theta = np.asarray(art[f"{g}/time"], float), np.asarray(art[f"{g}/theta"], float)
    tp, php = np.asarray(art[f"{g}/tilt_profile/time"], float), np.asarray(art[f"{g}/tilt_profile/phi"], float)
    a = art.group_attrs.get(g, {})
    t_f = float(a.get("t_f", t[-1]))
    with styled():
        fig = new_figure((9.0, 4.4))
        axs = fig.subplots(1, 3, width_ratios=[2.2, 2.2, 1.2])
        ax = axs[0]
        steps = int(np.ceil(tp[-1] / t_f - 1e-9))
        for k in range(steps):
            ax.plot(t + k * t_f, np.degrees(theta), color=COLORS["simulated"], label="on the walker" if k == 0 else None)
        if f"{g}/bench/time" in art:
            ax.plot(np.asarray(art[f"{g}/bench/time"], float), np.degrees(np.asarray(art[f"{g}/bench/theta"], float)),
                    color=COLORS["measured"], label="on the fixed bench (simulate-tray)")
        ax.set_xlabel("t (s)")
        ax.set_ylabel(r"$\theta$ (deg)")
        legend_above(ax, ncols=1)
        ax = axs[1]
        ax.plot(tp, np.degrees(php), color=COLORS["tilt"])
        ax.set_xlabel("t (s)")
        ax.set_ylabel(r"tilt profile $\phi$ (deg)")
        ax = axs[2]
        vals = [float(a.get(k, np.nan)) for k in ("hip_effort", "template_hip_effort", "locked_hip_effort")]
        ax.bar(["design", "template", "locked\nball"], vals, color=[COLORS["pelvis"], COLORS["ground"], COLORS["fit"]])
        ax.set_ylabel(r"hip effort $\int u^2 dt$ (N$^2$ m$^2$ s)")
        ratio = float(a.get("ratio_to_locked", np.nan))
        verdict = "" if not np.isfinite(ratio) else (f"; ratio to the locked ball {ratio:.3g}"
                                                     + (" (the tray does not help here)" if ratio >= 1 else ""))
        set_title(fig, f"Design {row}: R = {float(a.get('R', np.nan)):.3f} m, mount {float(a.get('mount', np.nan)):.3f} m, "
                       f"alpha {float(a.get('alpha_min_deg', np.nan)):.0f}..{float(a.get('alpha_max_deg', np.nan)):.0f} deg",
                  f"{sources.short_path(art.path, 2)}; the bench run differs from the walker's path (the walker's "
                  f"ball also feels the hip's acceleration){verdict}")
        return save_figure(fig, path)


def design_rows(source: Any) -> list[str]:
    """The row labels of the design artifact ``source``."""
    art = sources.load(source, "design", ["table/row"])
    return [v.decode() if isinstance(v, bytes) else str(v) for v in np.asarray(art["table/row"]).ravel()]
