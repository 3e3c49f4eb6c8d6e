"""`coretray solve-gait` end to end: artifact layout, summary, exit codes."""

from __future__ import annotations

import numpy as np
import pytest

import json

from coretray_cli.cli import main
from coretray_cli.io.artifacts import read_artifact



def _run(argv, capsys):
    try:
        main(argv)
        code = 0
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def test_sweep_writes_the_artifact(tmp_path, ps_file, capsys):
    out = tmp_path / "gait.h5"
    code, stdout, _ = _run(["solve-gait", "--tl", "0.2:0.3:0.05", "--ps", str(ps_file), "--intervals", "16",
                            "--max-intervals", "64", "-o", str(out)], capsys)
    assert code == 0
    assert "3/3 step lengths feasible, 3 of them with physically valid strikes" in stdout
    art = read_artifact(out, "solve-gait")
    np.testing.assert_allclose(art["summary/TL"], [0.2, 0.25, 0.3])
    assert art["summary/feasible"].all() and art["summary/strikes_valid"].all()
    g = art.group_attrs["gaits/TL_0.250"]
    for key in ("feasible", "solver_status", "iterations", "solve_time_s", "t_f", "max_constraint_violation",
                "local_defect", "strike_valid"):
        assert key in g
    # refined from 16 intervals towards local_defect <= 1e-3 (the default --defect-tol), capped at 64
    n = int(g["n_intervals"])
    assert n == 64 and g["refinement_rounds"] == 1
    hist = np.atleast_1d(g["defect_history"])
    assert hist.size == 2 and hist[0] > 1e-3 and hist[-1] == g["local_defect"] < hist[0] / 4
    assert art["gaits/TL_0.250/mesh"].shape == (n + 1,) and art["summary/n_intervals"][1] == n
    assert art["gaits/TL_0.250/x"].shape == (2 * n + 1, 6) and art["gaits/TL_0.250/u"].shape == (2 * n + 1, 2)
    assert art["gaits/TL_0.250/grf"].shape == (2 * n + 1, 2) and art.units["gaits/TL_0.250/time"] == "s"
    assert json.loads(art.attrs["mesh_refinement"])["defect_tol"] == 1e-3
    assert "mesh refinement to local_defect <= 0.001" in " ".join(stdout.split())
    assert art["gaits/TL_0.250/time"][-1] == pytest.approx(g["t_f"])
    assert list(np.atleast_1d(art.attrs["sweep_order"])) == [0.3, 0.25, 0.2]
    guess = json.loads(art.attrs["initial_guess"])
    assert guess["x0"] == [-0.17, 0.34, 0.25, 1.45, 0.53, -0.39]
    assert g["warm_start_from"] == "0.3"
    # one forward swing per step is constrained and counted by default
    assert art.attrs["swing_constraint"].startswith("one forward swing per step")
    assert json.loads(art.attrs["second_pass"])["enabled"] is True
    assert "continuation_via" in g                      # the stepping stones of a failed warm start, if any
    assert art["summary/swing_valid"].all() and art.attrs["n_valid"] == 3
    assert g["swing_valid"] and g["swing_crossings"] == 1
    assert "3 with a single forward swing, 3 with both" in " ".join(stdout.split())
    assert "inputs piecewise linear" in art.attrs["transcription"]


def test_multi_swing_flag_drops_the_constraint(tmp_path, ps_file, capsys):
    out = tmp_path / "m.h5"
    code, stdout, _ = _run(["solve-gait", "--tl", "0.3", "--ps", str(ps_file), "--intervals", "16",
                            "--multi-swing", "--objective", "regularised", "--defect-tol", "0", "-o", str(out)], capsys)
    assert code == 0
    art = read_artifact(out, "solve-gait")
    assert art.attrs["swing_constraint"].startswith("none") and art.attrs["objective"] == "regularised"
    assert "swing_crossings" in art.group_attrs["gaits/TL_0.300"]          # still checked


def test_single_infeasible_tl_exits_1(tmp_path, ps_file, capsys):
    code, _, err = _run(["solve-gait", "--tl", "1.8", "--ps", str(ps_file), "--intervals", "10",
                         "-o", str(tmp_path / "g.h5")], capsys)
    assert code == 1
    assert "no feasible gait for TL = 1.8 m: Ipopt status" in err
    assert (tmp_path / "g.h5").exists()          # the failed attempt is still recorded


def test_non_periodic_ps_exits_2(tmp_path, capsys, ps_writer):
    ps = ps_writer(tmp_path / "u.h5", periodic=False)
    code, _, err = _run(["solve-gait", "--tl", "0.3", "--ps", str(ps), "-o", str(tmp_path / "g.h5")], capsys)
    assert code == 2 and "--ps-tolerance" in err and "Traceback" not in err


def test_missing_default_ps_says_how_to_make_one(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("coretray_cli.gait.ps._CHECKOUT", tmp_path)     # as if no sample run is bundled
    code, _, err = _run(["solve-gait", "--tl", "0.3", "--biped", str(
        __import__("pathlib").Path(__file__).resolve().parents[2] / "configs/biped/paper.yaml"),
        "-o", str(tmp_path / "g.h5")], capsys)
    assert code == 2 and "fit-ps" in err and "sample_runs/end_to_end/ps.h5" in err


def test_bad_tl(tmp_path, ps_file, capsys):
    code, _, err = _run(["solve-gait", "--tl", "a:b", "--ps", str(ps_file), "-o", str(tmp_path / "g.h5")], capsys)
    assert code == 2 and "--tl" in err


def test_step_time_cycle_fixes_t_f(tmp_path, ps_file, capsys):
    out = tmp_path / "g.h5"
    code, _, _ = _run(["solve-gait", "--tl", "0.25,0.3", "--ps", str(ps_file), "--intervals", "16",
                       "--step-time", "cycle", "--defect-tol", "0", "-o", str(out)], capsys)
    assert code == 0                               # a sweep reports infeasible TL, it does not fail
    art = read_artifact(out, "solve-gait")
    np.testing.assert_allclose(art["summary/t_f"], [2.5, 2.5])
    assert art.attrs["step_time"] == 2.5
    assert json.loads(art.attrs["mesh_refinement"]) == {"enabled": False}
    assert list(art["summary/n_intervals"]) == [16, 16]


def test_bad_defect_tol(tmp_path, ps_file, capsys):
    code, _, err = _run(["solve-gait", "--tl", "0.3", "--ps", str(ps_file), "--defect-tol", "-1",
                         "-o", str(tmp_path / "g.h5")], capsys)
    assert code == 2 and "--defect-tol" in err


def test_bad_controls(tmp_path, ps_file, capsys):
    code, _, err = _run(["solve-gait", "--tl", "0.3", "--ps", str(ps_file), "--controls", "cubic",
                         "-o", str(tmp_path / "g.h5")], capsys)
    assert code == 2 and "--controls" in err and "linear, quadratic" in err
    assert not (tmp_path / "g.h5").exists()
