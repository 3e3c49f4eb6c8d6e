"""Animation of the walker over a few steps (GIF via matplotlib's PillowWriter)."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
from PIL import Image

from coretray_cli.report.gait_figures import gait_numbers, pelvis_label
from coretray_cli.report.style import COLORS, PALETTE, RC, new_figure, styled
from coretray_cli.report.walker import Gait, walk

#: GIF resolution (dots per inch): small files, still readable.
ANIMATION_DPI = 80


def _view_limits(gait: Gait, w) -> tuple[float, float, tuple[float, float], tuple[float, float]]:
    """Rail span (d_lo, d_hi, m) and x, y limits (m) holding the walk ``w`` of ``gait`` and its ground."""
    r = gait.r
    d_lo = float(np.min(gait.d_t)) - 0.03
    d_hi = float(np.max(gait.d_t)) + 0.03
    ends = [w.hip + d_lo * w.rail, w.hip + d_hi * w.rail]
    pts = np.vstack([w.foot_a, w.foot_b, w.hip, w.pelvis] + ends +
                    ([w.torso] if w.torso is not None else []))
    xlim = (pts[:, 0].min() - 0.15 * r, pts[:, 0].max() + 0.15 * r)
    ground = -np.tan(gait.gamma) * np.array(xlim)
    ylim = (min(0.0, float(ground.min()), float(pts[:, 1].min())) - 0.05 * r,
            float(pts[:, 1].max()) + 0.1 * r)
    return d_lo, d_hi, xlim, ylim


def _draw_background(ax, gait: Gait, w, xlim, ylim) -> None:
    """Ground of ``gait``, the stance feet of the walk ``w``, limits ``xlim``, ``ylim`` (m) and labels on ``ax``."""
    gx = np.array(xlim)
    ax.plot(gx, -np.tan(gait.gamma) * gx, color=COLORS["ground"], lw=2.5)
    ax.plot(w.stance_feet[:, 0], w.stance_feet[:, 1], "|", ms=8, color=COLORS["ground"])
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_aspect("equal")
    ax.set_xlabel("sagittal position x (m)")
    ax.set_ylabel("height z (m)")


def _walker_artists(ax, w) -> dict:
    """Empty lines (legs, rail, torso, hip, pelvis mass, trail) and the clock text on ``ax`` for the walk ``w``."""
    torso_color = PALETTE[3]
    leg_a, = ax.plot([], [], color=COLORS["stance"], lw=3, solid_capstyle="round", label="leg A")
    leg_b, = ax.plot([], [], color=COLORS["swing"], lw=3, solid_capstyle="round", label="leg B")
    rail, = ax.plot([], [], color="0.3", lw=1.2)
    torso, = ax.plot([], [], color=torso_color, lw=3, marker="o", markevery=[1], mfc=torso_color,
                     mec="k", ms=7, label="torso" if w.torso is not None else None)
    hip, = ax.plot([], [], "o", ms=7, color="k")
    mass, = ax.plot([], [], "s", ms=11, mfc=COLORS["pelvis"], mec="k", label="pelvis mass")
    trail, = ax.plot([], [], color=COLORS["pelvis"], lw=0.8, alpha=0.6)
    clock = ax.text(0.01, 0.97, "", transform=ax.transAxes, va="top", fontsize=8)
    return {"leg_a": leg_a, "leg_b": leg_b, "rail": rail, "torso": torso, "hip": hip, "mass": mass,
            "trail": trail, "clock": clock}


def _set_animation_title(fig, gait: Gait, n_steps: int, width: float) -> None:
    """Title of the animation of ``n_steps`` steps of ``gait`` on ``fig``, wrapped to ``width`` (in)."""
    steps = f"{n_steps} steps" + (f" ({gait.K}-step cycle)" if gait.K > 1 else "")
    title = (f"Walker, TL = {gait.tl:.2f} m gait, {steps}: {pelvis_label(gait.pelvis)}"
             + (" (elastic answer)" if gait.elastic else ""))
    about = f"{gait.source}; {gait_numbers(gait)}; real time"
    chars = int(12 * width)                       # characters a line of this width holds
    fig.suptitle("\n".join(textwrap.wrap(title, chars) + textwrap.wrap(about, chars)),
                 fontsize=RC["axes.titlesize"], linespacing=1.3)


def _frame_drawer(art: dict, w, gait: Gait, fps: float, d_lo: float, d_hi: float):
    """``draw(i)``: the artists ``art`` set to frame i of the walk ``w`` of ``gait`` (rail from
    ``d_lo`` to ``d_hi`` (m), a trail of one step at ``fps``); returns the artists."""
    leg_a, leg_b, rail, torso = art["leg_a"], art["leg_b"], art["rail"], art["torso"]
    hip, mass, trail, clock = art["hip"], art["mass"], art["trail"], art["clock"]

    def draw(i: int):
        h, a, b, p, e = w.hip[i], w.foot_a[i], w.foot_b[i], w.pelvis[i], w.rail[i]
        leg_a.set_data([a[0], h[0]], [a[1], h[1]])
        leg_b.set_data([b[0], h[0]], [b[1], h[1]])
        rail.set_data([h[0] + d_lo * e[0], h[0] + d_hi * e[0]], [h[1] + d_lo * e[1], h[1] + d_hi * e[1]])
        if w.torso is not None:
            torso.set_data([h[0], w.torso[i, 0]], [h[1], w.torso[i, 1]])
        hip.set_data([h[0]], [h[1]])
        mass.set_data([p[0]], [p[1]])
        lo = max(0, i - int(fps * gait.t_f))
        trail.set_data(w.pelvis[lo:i + 1, 0], w.pelvis[lo:i + 1, 1])
        clock.set_text(f"t = {w.time[i]:.2f} s, step {w.step[i] + 1}")
        return leg_a, leg_b, rail, torso, hip, mass, trail, clock

    return draw


def _blit_frames(fig, ax, draw, n: int, dpi: int) -> list:
    """RGB images of the ``n`` frames ``draw(i)`` sets on ``ax``, blitted over ``fig``'s background at ``dpi``."""
    moving = draw(0)
    for artist in moving:
        artist.set_animated(True)
    fig.set_dpi(dpi)
    canvas = fig.canvas
    canvas.draw()                    # static background, laid out once
    fig.set_layout_engine("none")
    background = canvas.copy_from_bbox(fig.bbox)
    frames = []
    for i in range(n):
        canvas.restore_region(background)
        for artist in draw(i):
            ax.draw_artist(artist)
        rgb = Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3].copy())
        frames.append(rgb)
    return frames


def make_walker_animation(gait: Gait, path: str | Path, n_steps: int = 4, fps: float = 25.0,
                          dpi: int = ANIMATION_DPI) -> tuple[Path, int]:
    """Animate ``n_steps`` steps of the stored cycle of ``gait`` as a GIF at ``path`` (``dpi``
    dots per inch); return (path, frames).

    Rendered by blitting: the static background is drawn once and only the
    walker is redrawn per frame; frames share one adaptive palette.
    The cycle's steps follow in order (0, 1, ..., K-1, 0, ...), each standing on the
    foot where the previous swing foot struck; the legs swap roles at each strike
    (leg A blue, leg B orange). The pelvis mass slides along its rail through the hip
    (level, at half the inter-leg angle, or perpendicular to the torso link). Played in
    real time at ``fps`` frames per second.
    """
    path = Path(path)
    if path.suffix.lower() != ".gif":
        raise ValueError(f"animation is written as GIF; got {path.name}")
    w = walk(gait, n_steps=n_steps, fps=fps)
    d_lo, d_hi, xlim, ylim = _view_limits(gait, w)
    with styled():
        width = float(np.clip(3.0 * (xlim[1] - xlim[0]) / (ylim[1] - ylim[0]) + 1.0, 5.0, 10.0))
        fig = new_figure((round(width, 2), 4.6))
        ax = fig.subplots()
        _draw_background(ax, gait, w, xlim, ylim)
        art = _walker_artists(ax, w)
        fig.legend(loc="outside lower center", ncols=4, fontsize=7, frameon=False)
        _set_animation_title(fig, gait, n_steps, width)
        n = w.time.size
        frames = _blit_frames(fig, ax, _frame_drawer(art, w, gait, fps, d_lo, d_hi), n, dpi)
    _save_gif(frames, path, fps)
    return path, n


def _save_gif(frames: list, path: Path, fps: float) -> None:
    """Write RGB frames as a looping GIF with one palette (from the first frame)."""
    palette = frames[0].quantize(colors=128, method=Image.Quantize.MEDIANCUT)
    indexed = [f.quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    indexed[0].save(tmp, format="GIF", save_all=True, append_images=indexed[1:],
                    duration=int(round(1000.0 / fps)), loop=0, optimize=False, disposal=1)
    tmp.replace(path)
