"""Biped config: bundled files load, bad values are refused with the key named."""

from __future__ import annotations

import math

import pytest

from coretray_cli.config.biped import BipedConfig, load_biped
from coretray_cli.errors import InputError


def test_paper_config_is_table_ii(repo):
    cfg = load_biped(repo / "configs/biped/paper.yaml")
    assert (cfg.M_t, cfg.m, cfg.r, cfg.a) == (1.089, 0.544, 1.0, 0.5)
    assert cfg.mu == 0.6 and cfg.slope_deg == 0.0 and cfg.impact == "locked_rail"
    assert cfg.bounds.q == pytest.approx((-math.pi / 2, math.pi / 2))
    assert cfg.bounds.d_t == (-0.1, 0.5) and cfg.bounds.u1 == (-100, 100) and cfg.bounds.u2 == (-100, 100)
    assert cfg.bounds.qdot == (-5, 5) and cfg.bounds.d_t_dot == (-5, 5)
    assert cfg.initial_guess.x0 == (-0.17, 0.34, 0.25, 1.45, 0.53, -0.39)
    assert cfg.initial_guess.xf == (0.34, -0.17, 0.25, 1.66, -3.25, -0.42)


def test_goswami_config(repo):
    cfg = load_biped(repo / "configs/biped/goswami.yaml")
    assert (cfg.M_t, cfg.m, cfg.r, cfg.a) == (10.0, 5.0, 1.0, 0.5)
    assert cfg.gamma == pytest.approx(math.radians(3.0))


@pytest.mark.parametrize("patch, field, words", [
    ({"m": -1}, "m", "greater than 0"),
    ({"a": 1.5}, "(top level)", "beyond the leg length"),
    ({"impact": "sticky"}, "impact", "locked_rail"),
    ({"mount_offset": 0.9}, "(top level)", "outside the d_t bounds"),
    ({"step_time": [1.0, 0.5]}, "step_time", "below the upper bound"),
    ({"bounds": {"q_deg": [-120, 90]}}, "bounds.q_deg", "hip below the foot"),
    ({"colour": "red"}, "colour", "unknown key"),
])
def test_bad_values_named(tmp_path, repo, patch, field, words):
    import yaml
    data = yaml.safe_load((repo / "configs/biped/paper.yaml").read_text())
    data.update(patch)
    path = tmp_path / "b.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(InputError) as exc:
        load_biped(path)
    assert exc.value.field == field
    assert words in exc.value.reason
    assert str(path) in exc.value.message


def test_defaults_fill_in():
    cfg = BipedConfig(M_t=1, m=1, r=1, a=0.5)
    assert cfg.impact == "locked_rail" and cfg.mu == 0.6
