"""One design's chain: the pump follows each tray, the stages' artifacts, failed designs."""

import json
import math

import numpy as np
import pytest

from coretray_cli.config.base import parse_config
from coretray_cli.config.tray import TrayConfig
from coretray_cli.errors import InputError
from coretray_cli.io.artifacts import read_artifact
from coretray_cli.sweep.chain import run_design
from coretray_cli.sweep.execute import task_for
from coretray_cli.sweep.spec import load_sweep
from coretray_cli.sweep.tilt import pump_tilt
from sweep_data import PUMP, REPO, small_spec, write_spec
from tray_data import base_tray


def _tray(R, alpha_deg):
    data = base_tray()
    data["tray"].update(R=R, alpha={"value_deg": alpha_deg})
    return parse_config(data, TrayConfig)


@pytest.mark.parametrize("R, alpha_deg", [(0.15, 20), (0.2, 30), (0.3, 40)])
def test_the_pump_runs_at_its_ratio_of_each_trays_small_oscillation_frequency(R, alpha_deg):
    cfg = _tray(R, alpha_deg)
    tilt, omega0, f = pump_tilt(cfg, dict(PUMP, ramp=0.0))
    # docs/model.md: omega^2 = g |sin phi| / (R (1 + K^2 sec^2 alpha(0) / R_B^2))
    K, RB = math.sqrt(0.4) * 0.05715, 0.05715
    expect = math.sqrt(9.81 * math.sin(math.radians(12)) /
                       (R * (1 + K ** 2 / (math.cos(math.radians(alpha_deg)) ** 2 * RB ** 2))))
    assert omega0 == pytest.approx(expect, rel=1e-12)
    assert f == pytest.approx(2.12 * expect / (2 * math.pi), rel=1e-12)
    t = np.linspace(0.0, 3.0, 301)
    np.testing.assert_allclose(tilt.phi(t), math.radians(-12) + math.radians(7) *
                               np.sin(2 * math.pi * f * t - math.pi / 2), atol=1e-15)


def test_on_the_hardware_tray_the_pump_is_the_end_to_end_profile():
    # configs/tilt/end_to_end.yaml pumps the hardware tray at 0.87 Hz
    _, _, f = pump_tilt(_tray(0.2, 30), dict(PUMP, ramp=0.0))
    assert f == pytest.approx(0.87, rel=2e-4)


def _task(tmp_path, index, **changes):
    sw = load_sweep(write_spec(tmp_path, small_spec(**changes)))
    d = next(d for d in sw.designs() if d.index == index)
    return d, task_for(sw, d, tmp_path / "out", "coretray sweep test")


@pytest.mark.slow
def test_a_design_writes_its_stage_artifacts_and_one_row_per_tl(tmp_path):
    # design 2: R = 0.2 m under the pump, solved with the level pelvis (not the walker
    # config's bisecting one), the ball's own clock and its phase fixed at 0
    gait = dict(small_spec()["gait"], pelvis=["level"], step_time=["cycle"], phase=0.0)
    d, task = _task(tmp_path, 2, gait=gait)
    rec = run_design(task)
    assert rec["status"] == "ok", rec["error"]
    folder = tmp_path / "out" / "designs" / d.folder_name
    on_disk = json.loads((folder / "result.json").read_text())
    assert json.dumps(on_disk["gait"]) == json.dumps(rec["gait"])
    for name, stage in (("sim.h5", "simulate-tray"), ("ps.h5", "fit-ps"), ("gait.h5", "solve-gait")):
        art = read_artifact(folder / name, stage)
        assert art.attrs["coretray_version"] and d.folder_name in art.attrs["command"]
    assert parse_config(__import__("yaml").safe_load((folder / "tray.yaml").read_text()),
                        TrayConfig).tray.R == 0.2
    # pumped at 2.12 omega_0 the hardware tray's ball makes the bundled sample's round trip
    # (2.255 s, tracked from the end_to_end video) and travels most of the tray
    design = rec["design"]
    assert design["cycle_duration"] == pytest.approx(2.255, abs=0.01)
    assert design["travel_fraction"] > 0.7 and design["n_round_trips"] >= 2
    assert design["ps_max"] - design["ps_min"] == pytest.approx(0.37, abs=0.02)
    # the rows are the solve-gait artifact's summary, solved with the design's options
    rows = rec["gait"]
    gart = read_artifact(folder / "gait.h5", "solve-gait")
    assert [r["TL"] for r in rows] == [0.25, 0.3] == list(gart["summary/TL"])
    np.testing.assert_array_equal([r["t_f"] for r in rows], gart["summary/t_f"])
    assert gart.attrs["pelvis"] == "level" and gart.attrs["step_time"] == "cycle"
    assert gart.attrs["step_time_s"] == pytest.approx(design["cycle_duration"], rel=1e-12)
    assert gart.attrs["phase"] == 0.0 and gart.attrs["n_intervals"] == 16
    assert gart.attrs["swing_constraint"].startswith("none")
    assert any(r["feasible"] for r in rows)
    for r in rows:
        assert r["t_f"] == pytest.approx(design["cycle_duration"], rel=1e-9)
        if r["feasible"]:
            assert r["s_0"] == 0.0 and r["support_moment_peak"] > 0      # the level rail's couple


def test_a_ball_that_never_completes_a_round_trip_is_a_failed_design(tmp_path):
    d, task = _task(tmp_path, 1)                     # R = 0.18 m, the weak pump
    rec = run_design(task)
    assert rec["status"] == "failed" and rec["failure"] == "design" and rec["stage"] == "fit-ps"
    assert "never completes a round trip" in rec["error"] and rec["gait"] == []
    folder = tmp_path / "out" / "designs" / d.folder_name
    assert (folder / "sim.h5").is_file() and not (folder / "ps.h5").exists()
    assert json.loads((folder / "result.json").read_text())["status"] == "failed"
    assert math.isnan(rec["design"]["cycle_duration"]) and rec["design"]["theta_max"] < math.radians(70)


def test_a_round_trip_that_covers_too_little_of_the_tray_is_refused(tmp_path):
    d, task = _task(tmp_path, 0, fit_ps={"min_travel_fraction": 0.95})
    rec = run_design(task)
    assert rec["status"] == "failed" and rec["stage"] == "fit-ps"
    assert "no end-to-end travel" in rec["error"] and "min_travel_fraction = 0.95" in rec["error"]
    assert 0.5 < rec["design"]["travel_fraction"] < 0.95


def test_a_torso_needs_the_walkers_torso_block(tmp_path):
    import yaml

    biped = yaml.safe_load((REPO / "configs/biped/paper.yaml").read_text())
    biped["pelvis"].pop("torso")
    (tmp_path / "biped.yaml").write_text(yaml.safe_dump(biped))
    data = small_spec(biped=str(tmp_path / "biped.yaml"), gait={"pelvis": ["bisecting", "torso"]})
    with pytest.raises(InputError, match="gait.pelvis: the torso pelvis model needs a pelvis.torso block"):
        load_sweep(write_spec(tmp_path, data))
    with pytest.raises(InputError, match="tl: TL = 2.5 m is beyond reach"):
        load_sweep(write_spec(tmp_path, small_spec(tl=[0.3, 2.5])))
