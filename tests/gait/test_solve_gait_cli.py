"""`coretray solve-gait` and `coretray passive-gait` end to end: artifact layout, summary, exit codes."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest

from coretray_cli.cli import main
from coretray_cli.io.artifacts import read_artifact

REPO = Path(__file__).resolve().parents[2]


def _run(argv, capsys):
    try:
        main(argv)
        code = 0
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, " ".join(out.err.split())


def test_default_sweep_writes_the_artifact(tmp_path, ps_file, capsys):
    out = tmp_path / "gait.h5"
    code, stdout, _ = _run(["solve-gait", "--tl", "0.25,0.3", "--ps", str(ps_file), "--intervals", "16",
                            "--max-intervals", "64", "-o", str(out)], capsys)
    assert code == 0
    text = " ".join(stdout.split())
    assert "2/2 step lengths have a gait that passes every check" in text
    art = read_artifact(out, "solve-gait")
    np.testing.assert_allclose(art["summary/TL"], [0.25, 0.3])
    assert art["summary/valid"].all() and art["summary/strikes_valid"].all() and art["summary/swing_valid"].all()
    # the ball's own clock: t_f is the PS's round trip, nothing re-timed; the phase was free
    np.testing.assert_allclose(art["summary/t_f"], 2.5)
    np.testing.assert_allclose(art["summary/time_scale"], 1.0)
    assert np.all((art["summary/s_0"] >= 0) & (art["summary/s_0"] < 1))
    assert art.attrs["pelvis"] == "bisecting" and art.attrs["objective"] == "effort"
    assert art.attrs["step_time"] == "cycle" and art.attrs["phase"] == "free" and not art.attrs["externally_supported"]
    assert np.isnan(art["summary/ps_deviation_needed"]).all()
    g = art.group_attrs["gaits/TL_0.250"]
    for key in ("feasible", "valid", "solver_status", "iterations", "t_f", "time_scale", "s_0", "mount_offset",
                "max_constraint_violation", "local_defect", "strike_valid", "swing_valid", "n_intervals"):
        assert key in g, key
    n = int(g["n_intervals"])
    assert art["gaits/TL_0.250/mesh"].shape == (n + 1,)
    assert art["gaits/TL_0.250/x"].shape == (2 * n + 1, 6) and art["gaits/TL_0.250/u"].shape == (2 * n + 1, 2)
    assert art.units["gaits/TL_0.250/x"] == "rad, rad, m, rad/s, rad/s, m/s"
    assert art.units["gaits/TL_0.250/d_des"] == "m" and "gaits/TL_0.250/support_moment" not in art
    assert list(np.atleast_1d(art.attrs["sweep_order"])) == [0.3, 0.25]
    assert json.loads(art.attrs["second_pass"])["enabled"] is True
    assert "inputs piecewise linear" in art.attrs["transcription"]


def test_level_pelvis_is_reported_externally_supported(tmp_path, ps_file, capsys):
    out = tmp_path / "level.h5"
    code, stdout, err = _run(["solve-gait", "--tl", "0.3", "--ps", str(ps_file), "--intervals", "16",
                              "--pelvis", "level", "--step-time", "free", "--defect-tol", "0", "-o", str(out)],
                             capsys)
    assert code == 0 and "externally supported" in err
    art = read_artifact(out, "solve-gait")
    assert art.attrs["externally_supported"] and art.attrs["objective"] == "fastest"
    tau = art["gaits/TL_0.300/support_moment"]
    assert art.units["gaits/TL_0.300/support_moment"] == "N m" and np.abs(tau).max() > 0.1
    assert art["summary/support_moment_peak"][0] == pytest.approx(np.abs(tau).max())
    assert art["summary/time_scale"][0] != pytest.approx(1.0, abs=1e-3)
    assert "re-timed" in " ".join(stdout.split())


def test_ps_none_is_the_compass_walker(tmp_path, capsys):
    """No tray: the mass held at the mount offset, here 0 (at the hip): the actuated compass gait."""
    biped = tmp_path / "compass.yaml"
    biped.write_text((REPO / "configs/biped/paper.yaml").read_text().replace("mount_offset: 0.2 ", "mount_offset: 0.0 "))
    out = tmp_path / "none.h5"
    code, _, _ = _run(["solve-gait", "--tl", "0.3", "--ps", "none", "--biped", str(biped), "--intervals", "16",
                       "--defect-tol", "0", "-o", str(out)], capsys)
    assert code == 0
    art = read_artifact(out, "solve-gait")
    assert art.attrs["ps"] == "none" and art.attrs["step_time"] == "free"
    x = art["gaits/TL_0.300/x"]
    np.testing.assert_allclose(x[:, 2], 0.0, atol=1e-12)             # the mass held at the hip
    code, _, err = _run(["solve-gait", "--tl", "0.3", "--ps", "none", "--phase", "0.2", "-o", str(out)], capsys)
    assert code == 2 and "--phase" in err


@pytest.mark.parametrize("argv, words", [
    (["--tl", "5"], "--tl: TL = 5 m is beyond reach"),
    (["--tl", "0.3", "--phase", "1.5"], "--phase: 1.5 is outside [0, 1)"),
    (["--tl", "0.3", "--phase", "soon"], "--phase: expected free or a value in [0, 1)"),
    (["--tl", "0.3", "--pelvis", "spine"], "--pelvis: unknown pelvis model"),
    (["--tl", "0.3", "--step-time", "20"], "--step-time: 20 s is outside the config's step_time bounds"),
    (["--tl", "0.3", "--step-time", "-1"], "--step-time: must be > 0 s"),
    (["--tl", "0.3", "--steps-per-cycle", "3"], "--steps-per-cycle: a round trip of the ball spans 1 or 2 steps"),
    (["--tl", "0.3", "--ps-tolerance", "-0.1"], "--ps-tolerance: must be >= 0 m"),
    (["--tl", "0.3", "--mount", "loose"], "--mount: expected config or free"),
    (["--tl", "a:b"], "--tl: cannot read"),
    (["--tl", "0.3", "--defect-tol", "-1"], "--defect-tol"),
    (["--tl", "0.3", "--controls", "cubic"], "--controls: expected one of linear, quadratic"),
])
def test_bad_options_exit_2_at_once_writing_nothing(tmp_path, ps_file, capsys, argv, words):
    out = tmp_path / "g.h5"
    t0 = time.perf_counter()
    code, _, err = _run(["solve-gait", *argv, "--ps", str(ps_file), "-o", str(out)], capsys)
    assert code == 2 and words in err and "Traceback" not in err, err
    assert time.perf_counter() - t0 < 1.0                # the solver never started
    assert not out.exists()


def test_bad_config_values(tmp_path, ps_file, capsys):
    src = (REPO / "configs/biped/paper.yaml").read_text()
    bad = tmp_path / "bad.yaml"
    bad.write_text(src.replace("inertia: 0.03", "inertia: 0.0"))
    code, _, err = _run(["solve-gait", "--tl", "0.3", "--ps", str(ps_file), "--biped", str(bad), "-o",
                         str(tmp_path / "g.h5")], capsys)
    assert code == 2 and "pelvis.torso.inertia" in err and str(bad) in err
    bad.write_text(src.replace("model: bisecting", "model: hinge"))
    code, _, err = _run(["solve-gait", "--tl", "0.3", "--ps", str(ps_file), "--biped", str(bad), "-o",
                         str(tmp_path / "g.h5")], capsys)
    assert code == 2 and "pelvis.model" in err


def test_cycle_needs_a_cycle_duration(tmp_path, capsys, ps_fit):
    from coretray_cli.io.artifacts import Dataset, write_artifact
    ps = write_artifact(tmp_path / "ps.h5", "fit-ps", {"coefficients": Dataset(ps_fit(0.17), "m")},
                        attrs={"form": "periodic"})
    code, _, err = _run(["solve-gait", "--tl", "0.3", "--ps", str(ps), "-o", str(tmp_path / "g.h5")], capsys)
    assert code == 2 and "cycle_duration" in err and "--step-time free" in err


def test_non_periodic_ps_exits_2(tmp_path, capsys, ps_writer):
    ps = ps_writer(tmp_path / "u.h5", periodic=False)
    code, _, err = _run(["solve-gait", "--tl", "0.3", "--ps", str(ps), "-o", str(tmp_path / "g.h5")], capsys)
    assert code == 2 and "periodic PS" in err and "Traceback" not in err
    assert not (tmp_path / "g.h5").exists()


def test_missing_default_ps_says_how_to_make_one(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("coretray_cli.gait.ps._CHECKOUT", tmp_path)     # as if no sample run is bundled
    code, _, err = _run(["solve-gait", "--tl", "0.3", "--biped", str(REPO / "configs/biped/paper.yaml"),
                         "-o", str(tmp_path / "g.h5")], capsys)
    assert code == 2 and "fit-ps" in err and "sample_runs/end_to_end/ps.h5" in err


@pytest.mark.slow
def test_passive_gait_command(tmp_path, capsys):
    out = tmp_path / "passive.h5"
    code, stdout, _ = _run(["passive-gait", "--biped", str(REPO / "configs/biped/goswami.yaml"), "-o", str(out)],
                           capsys)
    assert code == 0 and "2 limit cycles (1 stable)" in " ".join(stdout.split())
    art = read_artifact(out, "passive-gait")
    np.testing.assert_allclose(np.sort(art["period"]), [0.5819, 0.7343], atol=1e-4)
    assert art.units["period"] == "s" and art.units["step_length"] == "m" and art["x0"].shape == (2, 4)
    assert art["multipliers_abs"].shape == (2, 3) and list(art["stable"]) == [0, 1]
    assert art.attrs["slope_deg"] == pytest.approx(3.0)


def test_passive_gait_bad_input(tmp_path, capsys):
    out = tmp_path / "p.h5"
    code, _, err = _run(["passive-gait", "--guess", "1,2,3", "-o", str(out)], capsys)
    assert code == 2 and "--guess" in err and not out.exists()
    code, _, err = _run(["passive-gait", "--slope-deg", "45", "-o", str(out)], capsys)
    assert code == 2 and "--slope-deg" in err
    code, _, err = _run(["passive-gait", "--no-seeds", "-o", str(out)], capsys)
    assert code == 2 and "--guess" in err
