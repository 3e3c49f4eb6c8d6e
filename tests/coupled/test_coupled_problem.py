"""Coupled gaits through the gait layer: a checked periodic step, its energy books, passive legs, the elastic answer."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from coretray_cli.config.biped import load_biped
from coretray_cli.config.tray import load_tray
from coretray_cli.coupled.problem import CoupledGaitProblem
from coretray_cli.coupled.result import gait_outputs, simpson
from coretray_cli.coupled.stage import run_coupled_gait
from coretray_cli.errors import InputError
from coretray_cli.gait.refine import MeshRefinement
from coretray_cli.gait.solver import GaitSolver

REPO = Path(__file__).resolve().parents[2]
N = 12


@pytest.fixture(scope="module")
def configs():
    return load_biped(REPO / "configs/biped/paper.yaml"), load_tray(REPO / "configs/trays/hardware.yaml")


@pytest.fixture(scope="module")
def run(configs):
    biped, tray = configs
    prob = CoupledGaitProblem(biped, tray, objective="effort", step_time=0.9)
    return run_coupled_gait(prob, [0.3], n_intervals=N, tray_path="configs/trays/hardware.yaml")


@pytest.fixture(scope="module")
def gait(run):
    return run.problem, run.solutions[0]


def test_checked_periodic_gait(gait):
    prob, sol = gait
    assert sol.feasible and sol.physically_valid and sol.local_defect <= 1e-3
    assert sol.t_f == pytest.approx(0.9)
    out = gait_outputs(prob, sol)
    assert out["motor"]["within_limits"]
    lo, hi = prob.tray.tray.theta_limits
    assert lo - 1e-6 <= out["theta"].min() and out["theta"].max() <= hi + 1e-6     # Ipopt relaxes bounds by ~1e-8
    # periodic through the coupled strike, the ball and the tray included
    mdl, p = prob.model, prob.design.vector()
    x_plus = np.asarray(mdl.impact("locked_tilt")(sol.x[-1], p)[0]).ravel()
    np.testing.assert_allclose(x_plus, sol.x[0], atol=1e-6)
    assert mdl.step_length(sol.x[-1]) == pytest.approx(0.3, abs=1e-8)


def test_energy_books_of_the_step(gait):
    """E(t_f) - E(0) = int (qd . B u - c thetadot^2) dt along the step (the strike's loss is the rest)."""
    prob, sol = gait
    mdl, p = prob.model, prob.design.vector()
    E = np.array([float(mdl.energy(x, p)) for x in sol.x])
    P = np.array([float(mdl.input_power(x, u, p)) - float(mdl.dissipation(x, p)) for x, u in zip(sol.x, sol.u)])
    work = simpson(sol.time, P, sol.step)
    assert E[-1] - E[0] == pytest.approx(work, abs=1e-3 * max(1.0, abs(work)))
    # what the inputs put in per step is what the strike takes out
    E_plus = float(mdl.energy(np.asarray(mdl.impact("locked_tilt")(sol.x[-1], p)[0]).ravel(), p))
    assert E_plus - E[-1] == pytest.approx(-work, abs=1e-3)
    assert E_plus < E[-1]                           # a plastic strike loses energy


def test_passive_legs_walk_on_the_tray_alone(configs):
    """hip_torque none: the tilt motor is the only actuator, and the hardware tray makes a gait at TL 0.3."""
    biped, tray = configs
    prob = CoupledGaitProblem(biped, tray, hip_torque="none")
    assert prob.nu == 1 and prob.input_names == ["tau"]
    sol = GaitSolver(prob, n_intervals=N, refinement=MeshRefinement()).solve(0.3)
    assert sol.physically_valid and sol.local_defect <= 1e-3
    # the books close on the tilt alone: E(t_f) - E(0) = int (tau phi_dot - dissipation) dt, the power
    # computed without any hip column (a hip input that leaked into the dynamics would break it)
    mdl, p = prob.model, prob.design.vector()
    nq = prob.nq
    E = np.array([float(mdl.energy(x, p)) for x in sol.x])
    tau, phid = sol.u[:, -1], sol.x[:, nq + mdl.phi_index]
    P = tau * phid - np.array([float(mdl.dissipation(x, p)) for x in sol.x])
    work = simpson(sol.time, P, sol.step)
    assert E[-1] - E[0] == pytest.approx(work, abs=1e-3 * max(1.0, abs(work)))
    assert abs(work) > 1e-3                         # the tilt does real work within the step
    out = gait_outputs(prob, sol)
    assert out["motor"]["within_limits"]
    assert out["tilt_work"] > 0.01                  # the tray's work pays for the strike


@pytest.mark.slow
def test_a_weak_motor_gets_its_elastic_answer(configs, tmp_path):
    biped, tray = configs
    data = yaml.safe_load((REPO / "configs/trays/hardware.yaml").read_text())
    data["motor"]["rated_torque"] *= 0.3
    data["motor"]["peak_torque"] *= 0.3
    path = tmp_path / "weak.yaml"
    path.write_text(yaml.safe_dump(data))
    weak = load_tray(path)
    prob = CoupledGaitProblem(biped, weak, objective="effort", step_time=0.9)
    run = run_coupled_gait(prob, [0.3], n_intervals=8, refinement=MeshRefinement(tol=0.0), second_pass=False)
    sol = run.solutions[0]
    assert not run.valid(sol)
    ans = run.elastic[0.3]
    assert ans.quantity == "tilt_motor_factor_needed" and ans.found and ans.verified
    # the ball must at least be held against gravity near the tray's end: more than the weak motor's rating
    assert 1.5 < ans.value < 5.0
    assert run.answered(sol)
    out = gait_outputs(prob, ans.gait)
    assert out["motor"]["rms_torque"] <= 1.01 * ans.value * weak.motor.rated_torque * 264 * (1 + 1e-6)
    # the checked gait's attrs do not judge it against the nominal (weak) motor as "valid"
    from coretray_cli.coupled.elastic import voltage_note
    from coretray_cli.gait.elastic import VERIFY_FACTOR
    el = run.group_attrs()["gaits/TL_0.300/elastic"]
    assert "valid" not in el and el["verified"] and not el["within_nominal_motor_limits"]
    assert run.attrs()["elastic"]["verify_factor"] == VERIFY_FACTOR
    assert bool(voltage_note("motor", ans.active)) == any("supply voltage" in a for a in ans.active)
    assert set(voltage_note("motor", ans.active)) <= set(ans.notes)


def test_the_motor_answer_flags_an_active_supply_voltage():
    from coretray_cli.coupled.elastic import voltage_note
    assert voltage_note("motor", ["tilt motor supply voltage (upper)", "F_N >= min"])
    assert "supply voltage" in voltage_note("motor", ["tilt motor supply voltage"])[0]
    assert voltage_note("motor", ["tilt torque RMS <= rated"]) == []
    assert voltage_note("hip", ["tilt motor supply voltage"]) == []


def test_bad_options(configs):
    biped, tray = configs
    with pytest.raises(InputError, match="motor"):
        CoupledGaitProblem(biped, tray.model_copy(update={"motor": None}))
    with pytest.raises(InputError) as err:
        CoupledGaitProblem(biped, tray, free=frozenset({"R", "beta"}))
    assert err.value.field == "--free"
    with pytest.raises(InputError) as err:
        CoupledGaitProblem(biped, tray, step_time="cycle")
    assert err.value.field == "--step-time"
    with pytest.raises(InputError) as err:
        CoupledGaitProblem(biped, tray, step_time=50.0)
    assert "step_time bounds" in err.value.reason


def test_artifact_and_figures(run, configs, tmp_path):
    """The solve-gait --tray artifact has the tray's datasets with units, and report draws it."""
    import h5py

    from coretray_cli.io.artifacts import write_artifact
    from coretray_cli.report.build import build_report

    biped, tray = configs
    path = write_artifact(tmp_path / "coupled.h5", "solve-gait", run.datasets(), attrs=run.attrs(),
                          group_attrs=run.group_attrs(), config={"biped": biped, "tray": tray})
    with h5py.File(path) as f:
        g = f["gaits/TL_0.300"]
        for name, unit in (("theta", "rad"), ("phi", "rad"), ("tilt_torque", "N m"), ("electrical_power", "W"),
                           ("ball_position", "m"), ("motor_speed", "rad/s")):
            assert g[name].attrs["units"] == unit
        assert g["ball_position"].shape == (g["time"].shape[0], 3)
        assert "k_t i" in g["motor_torque"].attrs["description"]
        assert "rotor" in g["tilt_power"].attrs["description"]
        assert f.attrs["coupled"] == 1 and f["summary/valid"][0] == 1
        assert g.attrs["motor_within_limits"] == 1
    res = build_report(tmp_path / "figs", gait=path, tl=0.3)
    names = sorted(p.name for p in res.files)
    assert names == ["coupled_gait_TL0.300.png", "coupled_tl_sweep.png"]


def test_passive_legs_with_a_weaker_motor_get_the_hip_torque_they_need(configs, tmp_path):
    """At 0.7 times the motor the tray alone no longer makes the gait; a small hip torque does."""
    biped, _ = configs
    data = yaml.safe_load((REPO / "configs/trays/hardware.yaml").read_text())
    data["motor"]["rated_torque"] *= 0.7
    data["motor"]["peak_torque"] *= 0.7
    path = tmp_path / "weaker.yaml"
    path.write_text(yaml.safe_dump(data))
    prob = CoupledGaitProblem(biped, load_tray(path), hip_torque="none")
    run = run_coupled_gait(prob, [0.3], n_intervals=8, refinement=MeshRefinement(tol=0.0), second_pass=False)
    assert not run.valid(run.solutions[0])
    ans = run.elastic[0.3]
    assert ans.quantity == "hip_torque_needed" and ans.unit == "N m" and ans.found and ans.verified
    assert 0.0 < ans.value < 1.0                    # far below the biped's 100 N m
    hip = ans.gait.u[:, 0]
    assert np.abs(hip).max() <= 1.01 * ans.value * (1 + 1e-6)
