"""Tray config: the shipped designs load; every bad value is refused with file, key, reason."""

from __future__ import annotations

import copy
import math

import pytest
import yaml

from coretray_cli.config.tray import TrayConfig, load_tray
from coretray_cli.errors import InputError
from tray_data import base_tray

DESIGNS = ["hardware", "fig3b_constant", "fig3b_cosine_30", "fig3b_cosine_60",
           "fig3b_large_radius"]

BASE = base_tray()


def _write(tmp_path, data, name="tray.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def _edit(path_keys, value):
    data = copy.deepcopy(BASE)
    node = data
    for key in path_keys[:-1]:
        node = node[key]
    if value is _DELETE:
        del node[path_keys[-1]]
    else:
        node[path_keys[-1]] = value
    return data


_DELETE = object()


@pytest.mark.parametrize("name", DESIGNS)
def test_shipped_designs_load(repo, name):
    cfg = load_tray(repo / "configs" / "trays" / f"{name}.yaml")
    assert cfg.name == name
    assert cfg.ball.mass == 1.1 and cfg.ball.radius == 0.05715
    assert cfg.hall.gear_ratio == 264 and cfg.hall.counts_per_motor_rev == 24


def test_hardware_values(repo):
    cfg = load_tray(repo / "configs" / "trays" / "hardware.yaml")
    assert cfg.ball.K == pytest.approx(math.sqrt(0.4) * 0.05715, rel=1e-15)
    assert (cfg.tray.R, cfg.tray.h, cfg.tray.alpha.value_deg) == (0.20, 0.05, 30)
    assert cfg.damping.c == 0.01
    assert cfg.hall.rad_per_count == pytest.approx(2 * math.pi / 6336, rel=1e-15)
    assert cfg.tray.theta_limits == pytest.approx((-math.radians(80), math.radians(80)))


def test_large_radius_design_differs_only_in_R(repo):
    a = load_tray(repo / "configs" / "trays" / "fig3b_constant.yaml")
    b = load_tray(repo / "configs" / "trays" / "fig3b_large_radius.yaml")
    assert b.tray.R > a.tray.R
    assert a.tray.alpha == b.tray.alpha and a.ball == b.ball


def test_explicit_radius_of_gyration_is_used(tmp_path):
    cfg = load_tray(_write(tmp_path, _edit(["ball", "radius_of_gyration"], 0.04)))
    assert cfg.ball.K == 0.04


@pytest.mark.parametrize("keys, value, field, words", [
    (["tray", "R"], 0.0, "tray.R", "R must be > 0"),
    (["tray", "R"], -0.1, "tray.R", "R must be > 0"),
    (["ball", "radius"], 0.0, "ball.radius", "radius must be > 0"),
    (["ball", "mass"], -1.0, "ball.mass", "mass must be > 0"),
    (["ball", "radius_of_gyration"], 0.06, "ball.radius_of_gyration", "exceeds the ball radius"),
    (["ball", "radius_of_gyration"], 0.0, "ball.radius_of_gyration", "> 0"),
    (["tray", "alpha"], {"value_deg": 90}, "tray.alpha", ">= 90 deg"),
    (["tray", "alpha"], {"value_deg": -95}, "tray.alpha", ">= 90 deg"),
    # 1.2 + 0.5 cos(theta) reaches 97 deg only near theta = 0: must be found by sampling.
    (["tray", "alpha"], {"coefficients": [1.2, 0.5]}, "tray.alpha", ">= 90 deg"),
    # exceeds 90 deg only in a narrow spike around theta = 0.3 rad
    (["tray", "alpha"], {"formula": "0.5 + 1.2*exp(-((theta - 0.3)/0.01)**2)"},
     "tray.alpha", ">= 90 deg"),
    (["tray", "alpha"], {"formula": "sqrt(theta)"}, "tray.alpha", "not finite"),
    (["tray", "alpha"], {"table": {"theta_deg": [-80, 0, 80], "alpha_deg": [10, 91, 10]}},
     "tray.alpha", ">= 90 deg"),
    (["tray", "alpha"], {"table": {"theta_deg": [-60, 0, 60], "alpha_deg": [10, 20, 10]}},
     "tray.alpha", "covers theta"),
    (["tray", "alpha", "table"], {"theta_deg": [0, 0, 80], "alpha_deg": [1, 2, 3]},
     "tray.alpha.table", "strictly increasing"),
    (["tray", "alpha", "table"], {"theta_deg": [0, 80], "alpha_deg": [1, 2, 3]},
     "tray.alpha.table", "entries"),
    (["tray", "alpha"], {"value_deg": 30, "formula": "0.5"}, "tray.alpha", "exactly one"),
    (["tray", "alpha"], {}, "tray.alpha", "exactly one"),
    (["tray", "alpha"], {"formula": "__import__('os').system('true')"},
     "tray.alpha.formula", "not allowed"),
    (["tray", "alpha"], {"formula": "0.5 +"}, "tray.alpha.formula", "syntax"),
    (["tray", "alpha"], {"coefficients": []}, "tray.alpha.coefficients", "empty"),
    (["tray", "theta_limits_deg"], [-180, 80], "tray.theta_limits_deg", "(-180, 180)"),
    (["tray", "theta_limits_deg"], [-80, 200], "tray.theta_limits_deg", "(-180, 180)"),
    (["tray", "theta_limits_deg"], [40, -40], "tray.theta_limits_deg", "increasing"),
    (["tray", "theta_limits_deg"], [10, 10], "tray.theta_limits_deg", "increasing"),
    (["tray", "restitution"], 1.5, "tray.restitution", "[0, 1]"),
    (["tray", "restitution"], -0.1, "tray.restitution", "[0, 1]"),
    (["damping", "c"], -0.01, "damping.c", ">= 0"),
    (["gravity"], 0.0, "gravity", "> 0"),
    (["hall", "gear_ratio"], 0, "hall.gear_ratio", "> 0"),
    (["tray", "wobble"], 1, "tray.wobble", "unknown key"),
    (["extra"], 1, "extra", "unknown key"),
    (["tray", "R"], _DELETE, "tray.R", "missing"),
    (["gravity"], _DELETE, "gravity", "missing"),
    (["hall"], _DELETE, "hall", "missing"),
])
def test_bad_values_are_refused_with_file_key_and_reason(tmp_path, keys, value, field, words):
    path = _write(tmp_path, _edit(keys, value))
    with pytest.raises(InputError) as err:
        load_tray(path)
    exc = err.value
    assert exc.file == str(path)
    assert exc.field == field, exc.message
    assert words in exc.reason, exc.message
    assert exc.exit_code == 2
    assert exc.message.startswith(f"{path}: {field}: ")


def test_alpha_just_below_90_deg_is_accepted(tmp_path):
    cfg = load_tray(_write(tmp_path, _edit(["tray", "alpha"], {"value_deg": 89.9})))
    assert cfg.tray.alpha.value_deg == 89.9


def test_all_alpha_forms_are_accepted(tmp_path):
    for alpha in ({"coefficients": [0.5, 0.1, -0.05]},
                  {"table": {"theta_deg": [-80, -20, 30, 80], "alpha_deg": [20, 30, 35, 25]}},
                  {"formula": "0.5 + 0.1*cos(theta) - pi/100*theta**2"}):
        cfg = load_tray(_write(tmp_path, _edit(["tray", "alpha"], alpha)))
        assert cfg.tray.alpha.model_dump(exclude_none=True).keys() == alpha.keys()


def test_config_is_frozen_and_dynamics_key_ignores_damping():
    a = TrayConfig.model_validate(BASE)
    b = TrayConfig.model_validate(_edit(["damping", "c"], 0.5))
    c = TrayConfig.model_validate(_edit(["tray", "h"], 0.06))
    assert a.dynamics_key() == b.dynamics_key() != c.dynamics_key()
    with pytest.raises(Exception):
        a.gravity = 1.0
