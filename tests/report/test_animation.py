"""The walker GIF: frame count, timing, and a walker that moves."""

import numpy as np
import pytest
from PIL import Image

from coretray_cli.report.animation import make_walker_animation
from coretray_cli.report.walker import load_gait, walk

from report_factories import write_gait


def test_gif_has_one_frame_per_sample_of_the_walk(tmp_path):
    gait = load_gait(write_gait(tmp_path / "gait.h5", tls=(0.3,), infeasible=()), 0.3)
    path, n = make_walker_animation(gait, tmp_path / "walk.gif", n_steps=3, fps=20.0)
    assert n == walk(gait, n_steps=3, fps=20.0).time.size == 3 * round(gait.t_f * 20) + 1
    with Image.open(path) as im:
        assert im.format == "GIF" and im.n_frames == n
        assert im.info["duration"] == 50                      # ms per frame at 20 fps
        frames = []
        for k in (0, n // 2, n - 1):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB"), dtype=float))
    assert 100_000 > path.stat().st_size / n                  # small: bytes per frame
    # the walker moves: consecutive key frames differ, the axes and ground stay
    diff = [np.mean(np.any(a != b, axis=2)) for a, b in zip(frames, frames[1:])]
    assert all(0.001 < d < 0.2 for d in diff), diff


def test_animation_is_gif_only(tmp_path):
    gait = load_gait(write_gait(tmp_path / "gait.h5", tls=(0.3,), infeasible=()), 0.3)
    with pytest.raises(ValueError, match="GIF"):
        make_walker_animation(gait, tmp_path / "walk.mp4")


def test_stride_gif_plays_both_steps_and_keeps_the_torso_in_view(tmp_path):
    from report_factories import write_gait_run
    gait = load_gait(write_gait_run(tmp_path / "stride.h5", pelvis="torso", K=2, tls=(0.3,), T_c=1.0), 0.3)
    path, n = make_walker_animation(gait, tmp_path / "walk.gif", n_steps=3, fps=10.0)
    w = walk(gait, n_steps=3, fps=10.0)
    assert n == w.time.size == 3 * 5 + 1 and w.cycle_step.tolist()[::5] == [0, 1, 0, 0]
    with Image.open(path) as im:
        assert im.n_frames == n
        im.seek(n // 2)
        rgb = np.asarray(im.convert("RGB"), dtype=float)
    # the torso (pink, PALETTE[3]) is drawn in the axes, above the legend at the bottom: not clipped
    pink = np.all(np.abs(rgb - [204, 121, 167]) < 40, axis=2)
    assert pink[: int(0.75 * rgb.shape[0])].sum() > 30
