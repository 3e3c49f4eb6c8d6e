"""Animation of the walker over a few steps (GIF via matplotlib's PillowWriter)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from coretray_cli.report.style import COLORS, new_figure, set_title, styled
from coretray_cli.report.walker import Gait, walk

#: GIF resolution (dots per inch): small files, still readable.
ANIMATION_DPI = 80


def make_walker_animation(gait: Gait, path: str | Path, n_steps: int = 4, fps: float = 25.0,
                          dpi: int = ANIMATION_DPI) -> tuple[Path, int]:
    """Animate ``n_steps`` repetitions of the periodic step of ``gait`` as a GIF at ``path``
    (``dpi`` dots per inch); return (path, frames).

    Rendered by blitting: the static background is drawn once and only the
    walker is redrawn per frame; frames share one adaptive palette.
    Each step stands on the foot where the previous swing foot struck, and the
    legs swap roles at each strike (leg A blue, leg B orange). The pelvis mass
    slides along its rail through the hip as d_t(t) prescribes. Played in real
    time at ``fps`` frames per second.
    """
    path = Path(path)
    if path.suffix.lower() != ".gif":
        raise ValueError(f"animation is written as GIF; got {path.name}")
    w = walk(gait, n_steps=n_steps, fps=fps)
    r = gait.r
    xs = np.concatenate([w.foot_a[:, 0], w.foot_b[:, 0], w.pelvis[:, 0]])
    xlim = (xs.min() - 0.15 * r, xs.max() + 0.15 * r)
    d_lo = float(np.min(gait.x[:, 2])) - 0.03
    d_hi = float(np.max(gait.x[:, 2])) + 0.03
    with styled():
        width = min(10.0, max(5.0, 4.0 * (xlim[1] - xlim[0]) / (1.35 * r)))
        fig = new_figure((width, 4.0))
        ax = fig.subplots()
        gx = np.array(xlim)
        ax.plot(gx, -np.tan(gait.gamma) * gx, color=COLORS["ground"], lw=2.5)
        ax.plot(w.stance_feet[:, 0], w.stance_feet[:, 1], "|", ms=8, color=COLORS["ground"])
        ax.set_xlim(*xlim)
        ymin = min(0.0, float(np.min(-np.tan(gait.gamma) * gx)))
        ax.set_ylim(ymin - 0.05 * r, 1.15 * r)
        ax.set_aspect("equal")
        ax.set_xlabel("sagittal position x (m)")
        ax.set_ylabel("height z (m)")
        leg_a, = ax.plot([], [], color=COLORS["stance"], lw=3, solid_capstyle="round", label="leg A")
        leg_b, = ax.plot([], [], color=COLORS["swing"], lw=3, solid_capstyle="round", label="leg B")
        rail, = ax.plot([], [], color="0.3", lw=1.2)
        hip, = ax.plot([], [], "o", ms=7, color="k")
        mass, = ax.plot([], [], "s", ms=11, mfc=COLORS["pelvis"], mec="k", label="pelvis mass")
        trail, = ax.plot([], [], color=COLORS["pelvis"], lw=0.8, alpha=0.6)
        clock = ax.text(0.01, 0.97, "", transform=ax.transAxes, va="top", fontsize=8)
        fig.legend(loc="outside lower center", ncols=3, fontsize=7, frameon=False)
        set_title(fig, f"Walker, TL = {gait.tl:.2f} m gait repeated {n_steps} steps",
                  f"{gait.source}; t_f = {gait.t_f:.3f} s, real time")

        def draw(i: int):
            h, a, b, p = w.hip[i], w.foot_a[i], w.foot_b[i], w.pelvis[i]
            leg_a.set_data([a[0], h[0]], [a[1], h[1]])
            leg_b.set_data([b[0], h[0]], [b[1], h[1]])
            rail.set_data([h[0] + d_lo, h[0] + d_hi], [h[1], h[1]])
            hip.set_data([h[0]], [h[1]])
            mass.set_data([p[0]], [p[1]])
            lo = max(0, i - int(fps * gait.t_f))
            trail.set_data(w.pelvis[lo:i + 1, 0], w.pelvis[lo:i + 1, 1])
            clock.set_text(f"t = {w.time[i]:.2f} s, step {w.step[i] + 1}")
            return leg_a, leg_b, rail, hip, mass, trail, clock

        n = w.time.size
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
