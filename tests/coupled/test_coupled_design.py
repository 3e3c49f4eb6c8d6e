"""coretray design on a coarse mesh: a designed tray within its bounds that does no worse than the template,
checked by the re-solve from its own config and played on the bench; bad input exits 2 with nothing written."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from coretray_cli.cli import main
from coretray_cli.config.tray import load_tray
from coretray_cli.tray.stage import run_simulate_tray
from coretray_cli.tray.tilt import read_tilt_log

REPO = Path(__file__).resolve().parents[2]
TRAY = REPO / "configs/trays/hardware.yaml"


@pytest.fixture(scope="module")
def designed(tmp_path_factory):
    out = tmp_path_factory.mktemp("design")
    with pytest.raises(SystemExit) as exc:
        main(["design", "--tray", str(TRAY), "--tl", "0.3", "--step-time", "0.9", "--intervals", "10",
              "--defect-tol", "0", "-o", str(out)])
    assert exc.value.code in (0, None)
    return out


def test_design_writes_a_tray_every_stage_loads(designed):
    cfg = load_tray(designed / "tray.yaml")
    assert cfg.motor is not None and cfg.mount_offset is not None
    assert 0.03 - 1e-6 <= cfg.tray.R <= 0.3 + 1e-6
    th = np.linspace(*cfg.tray.theta_limits, 1001)
    alpha = np.degrees(sum(a * np.cos(k * th) for k, a in enumerate(cfg.tray.alpha.coefficients)))
    assert alpha.min() >= 10 - 0.05 and alpha.max() <= 60 + 0.05      # bounds held on a grid of 257 thetas
    # the bench run of tray.yaml + tilt.csv (what simulate-tray does)
    log = read_tilt_log(designed / "tilt.csv", cfg)
    assert log.t[-1] == pytest.approx(4 * 0.9, abs=0.01)
    run = run_simulate_tray(cfg, log, theta0=float(np.radians(-60.0)), cutoff_hz=25.0)
    assert np.all(np.isfinite(run.result.theta))


def test_design_does_no_worse_than_the_template(designed):
    with h5py.File(designed / "design.h5") as f:
        assert f.attrs["stage"] == "design"
        t = {k: f["table"][k][()] for k in f["table"] if k != "row"}
        assert f["table/hip_effort"].attrs["units"] == "N^2 m^2 s"
        row = f["rows"][f["table/row"][0].decode()]
        assert row["theta"].attrs["units"] == "rad" and "bench" in row
        assert row["locked/x"].attrs["units"] == "rad, rad, m, rad/s, rad/s, m/s"
        assert "q_st, q_sw, d_t" in row["locked/x"].attrs["description"]
        assert row["locked/u"].attrs["units"] == "N m, N"
    assert t["valid"][0] == 1
    assert t["hip_effort"][0] <= t["template_hip_effort"][0] * (1 + 1e-5) + 1e-8
    assert t["resolve_agrees"][0] == 1
    with h5py.File(designed / "design.h5") as f:
        a = f["rows"][f["table/row"][0].decode()].attrs
        assert a["resolve_t_f_difference"] == 0.0          # the step time is fixed: t_f agrees by construction
        assert a["resolve_phi_difference"] <= f.attrs["resolve_angle_tolerance"]
        assert a["resolve_theta_difference"] <= f.attrs["resolve_angle_tolerance"]
    assert np.isfinite(t["locked_hip_effort"][0]) and t["locked_hip_effort"][0] > 0
    assert t["ratio_to_locked"][0] == pytest.approx(t["hip_effort"][0] / t["locked_hip_effort"][0])
    assert t["rms_tilt_torque"][0] <= 264 * 0.014123 * (1 + 1e-6)


@pytest.mark.parametrize("args, field", [
    (["--R-bounds", "0.01,0.04", "--alpha-bounds-deg", "50,60"], "--R-bounds"),     # the ball does not fit
    (["--R-bounds", "0.3,0.03"], "--R-bounds"),                                      # inverted
    (["--alpha-bounds-deg", "60,10"], "--alpha-bounds-deg"),
    (["--free", "R,beta"], "--free"),
    (["--objective", "fastest", "--step-time", "0.9"], "--step-time"),
])
def test_bad_design_input(tmp_path, capsys, args, field):
    out = tmp_path / "d"
    with pytest.raises(SystemExit) as exc:
        main(["design", "--tray", str(TRAY), "--tl", "0.3", "-o", str(out)] + args)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and field in err
    assert not out.exists()


def test_motor_without_its_keys(tmp_path, capsys):
    text = TRAY.read_text().replace("  torque_constant: 0.016030   # N m/A (2.27 oz-in/A)\n", "")
    bad = tmp_path / "t.yaml"
    bad.write_text(text)
    with pytest.raises(SystemExit) as exc:
        main(["design", "--tray", str(bad), "--tl", "0.3", "-o", str(tmp_path / "d")])
    assert exc.value.code == 2
    assert "motor.torque_constant: required key is missing" in capsys.readouterr().err
    assert not (tmp_path / "d").exists()


@pytest.mark.slow
def test_shared_geometry_is_one_tray_for_all_rows(monkeypatch):
    from coretray_cli.config.biped import load_biped
    from coretray_cli.coupled.design import Designer, run_shared_design
    from coretray_cli.gait.refine import MeshRefinement

    calls = []      # the locked-ball baseline as run_design's (cold and warm starts), not solved here
    monkeypatch.setattr(Designer, "locked", lambda self, row, st: calls.append((row.TL, st)))
    run = run_shared_design(load_biped(REPO / "configs/biped/paper.yaml"), load_tray(TRAY), [0.2, 0.3], [0.9],
                            n_intervals=6, refinement=MeshRefinement(tol=0.0), locked_baseline=True)
    assert calls == [(0.2, 0.9), (0.3, 0.9)]
    assert run.shared_geometry and all(r.valid(None) for r in run.rows)
    a, b = (r.outputs["design"] for r in run.rows)
    assert a.R == pytest.approx(b.R, abs=1e-9) and a.mount == pytest.approx(b.mount, abs=1e-9)
    np.testing.assert_allclose(a.alpha, b.alpha, atol=1e-9)
    for r in run.rows:              # each row's hip effort held at its template's
        assert r.outputs["hip_effort"] <= r.template_outputs["hip_effort"] * (1 + 1e-5) + 1e-8
        assert r.resolve_agrees


@pytest.mark.parametrize("pelvis", ["bisecting", "torso"])
def test_locked_ball_effort_ignores_the_rail_force(pelvis):
    """The locked-ball baseline's effort counts the hip torque(s) only, not the rail force u2."""
    from coretray_cli.config.biped import load_biped
    from coretray_cli.coupled.design import locked_ball_problem

    cfg = load_biped(REPO / "configs/biped/paper.yaml")
    prob = locked_ball_problem(cfg, load_tray(TRAY), pelvis, 0.9)
    assert prob.input_names[-1] == "u2"
    run = prob.functions["running"]
    x, a = np.zeros(prob.nx), np.zeros(prob.na)
    e = np.zeros(len(prob.extras))
    hip = np.arange(1.0, prob.nu)
    L = lambda u2: float(run(x, np.r_[hip, u2], a, 0.3, 0.9, e, 0))
    assert L(0.0) == pytest.approx(float(np.sum(hip ** 2)))
    assert L(50.0) == pytest.approx(L(0.0))


def test_resolve_starts_at_the_design_with_its_multipliers():
    """The re-solve with the designed tray fixed is the design's NLP with the geometry held at its optimum:
    started there with the design's multipliers Ipopt stays (from the primal point alone it took 56
    iterations here and moved off; at 32 intervals TL 0.3 m, 0.9 s it ended on another gait)."""
    from coretray_cli.config.biped import load_biped
    from coretray_cli.coupled.design import Designer
    from coretray_cli.coupled.problem import DesignBounds
    from coretray_cli.gait.collocation import FAST_WARM_MAX_ITER
    from coretray_cli.gait.refine import MeshRefinement

    d = Designer(load_biped(REPO / "configs/biped/paper.yaml"), load_tray(TRAY), free=("R", "alpha", "mount"),
                 bounds=DesignBounds(), n_intervals=10, refinement=MeshRefinement(tol=0.0), locked_baseline=False)
    row = d.row(0.3, 0.9)
    assert row.found and row.resolve.feasible
    assert row.resolve.iterations <= FAST_WARM_MAX_ITER
    assert row.resolve.objective == pytest.approx(row.gait.objective, rel=1e-7)
    diff = row.resolve_differences()
    assert diff["theta"] < 1e-5 and diff["phi"] < 1e-5 and row.resolve_agrees


def test_resolve_check_can_fail_with_a_fixed_step_time():
    """With the step time fixed t_f agrees by construction: the check compares the hip effort and phi, theta."""
    from types import SimpleNamespace

    from coretray_cli.coupled.design import RESOLVE_ANGLE_TOL, DesignRow

    t = np.linspace(0.0, 0.9, 21)
    x = np.zeros((t.size, 8))
    x[:, 2], x[:, 3] = -1.0 + t, 0.3 * np.sin(7 * t)          # theta, phi
    u = np.column_stack([0.2 * np.cos(5 * t), np.sin(3 * t)])   # hip torque, tilt torque

    def gait(x=x, u=u):
        return SimpleNamespace(time=t, x=x, u=u, step=np.zeros(t.size, int), t_f=0.9, feasible=True)

    def row(resolve):
        r = DesignRow(0.3, 0.9, None, gait(), None, resolve=resolve)
        r.design_problem = None
        return r

    assert row(gait()).resolve_agrees
    for k in (2, 3):                                 # theta, phi off by more than the tolerance
        xb = x.copy()
        xb[:, k] += 2 * RESOLVE_ANGLE_TOL
        assert not row(gait(x=xb)).resolve_agrees
    ub = u.copy()
    ub[:, 0] *= 1.1                                  # the hip's effort 21 % higher
    assert not row(gait(u=ub)).resolve_agrees
    ub = u.copy()
    ub[:, 1] *= 3                                    # the tilt torque is not the hip's effort
    assert row(gait(u=ub)).resolve_agrees


@pytest.mark.parametrize("command", [["solve-gait", "--tray", str(TRAY)], ["design", "--tray", str(TRAY)]])
def test_unknown_pelvis_model(tmp_path, capsys, command):
    out = tmp_path / "out.h5" if command[0] == "solve-gait" else tmp_path / "d"
    with pytest.raises(SystemExit) as exc:
        main(command + ["--tl", "0.3", "--pelvis", "foo", "-o", str(out)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--pelvis" in err and "foo" in err
    assert not out.exists() and not list(tmp_path.iterdir())


def test_every_step_time_is_checked_before_solving(tmp_path, capsys):
    """The second step time is beyond the paper biped's step_time bounds [0.3, 10] s."""
    import time

    out = tmp_path / "d"
    t0 = time.perf_counter()
    with pytest.raises(SystemExit) as exc:
        main(["design", "--tray", str(TRAY), "--tl", "0.3", "--step-time", "0.9,50", "-o", str(out)])
    assert time.perf_counter() - t0 < 1.0
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--step-time" in err
    assert not out.exists()


def test_locked_ball_state_names_follow_the_pelvis_model():
    from coretray_cli.config.biped import load_biped
    from coretray_cli.coupled.design import Designer
    from coretray_cli.coupled.problem import DesignBounds

    d = Designer(load_biped(REPO / "configs/biped/paper.yaml"), load_tray(TRAY), free=("R",), bounds=DesignBounds(),
                 pelvis="torso")
    lp = d.locked_problem(0.9)
    assert lp.state_names[:4] == ["q_st", "q_sw", "q_T", "d_t"] and len(lp.state_units) == len(lp.state_names)
    assert lp.input_units == ["N m", "N m", "N"]


def test_the_artifact_embeds_the_pelvis_model_solved(tmp_path):
    """--pelvis level: the embedded biped config says level, not the config file's bisecting."""
    from coretray_cli.io.artifacts import read_artifact

    out = tmp_path / "level.h5"
    with pytest.raises(SystemExit) as exc:
        main(["solve-gait", "--tray", str(TRAY), "--pelvis", "level", "--tl", "0.3", "--step-time", "0.9",
              "--intervals", "8", "--defect-tol", "0", "-o", str(out)])
    assert exc.value.code in (0, None)
    art = read_artifact(out)
    assert art.config["biped"]["pelvis"]["model"] == "level"
    assert art.attrs["pelvis"] == "level"
