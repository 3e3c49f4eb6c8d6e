"""The gait problem: PS checks, the two formulations of d_t, the boundary functions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from coretray_cli.config.biped import load_biped
from coretray_cli.errors import InputError
from coretray_cli.gait.problem import GaitProblem
from coretray_cli.gait.ps import PelvisPath, load_ps
from coretray_cli.gait.solve import GaitSolver


REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def cfg():
    return load_biped(REPO / "configs/biped/paper.yaml")


def test_load_ps_reads_fit_ps(ps_file):
    ps = load_ps(ps_file)
    assert ps.form == "periodic" and ps.cycle_duration == 2.5
    np.testing.assert_allclose(ps.mismatch(), (0.0, 0.0), atol=1e-9)
    s = np.linspace(0, 1, 11)
    np.testing.assert_allclose(ps(s), np.polynomial.polynomial.polyval(s, ps.coefficients), atol=1e-14)
    # a 5th-order periodic fit of -0.17 cos(2 pi s) follows it to ~1 cm
    assert np.abs(ps(s) + 0.17 * np.cos(2 * np.pi * s)).max() < 0.03


def test_load_ps_refuses_bad_files(tmp_path):
    from coretray_cli.io.artifacts import Dataset, write_artifact
    bad = write_artifact(tmp_path / "bad.h5", "fit-ps", {"coefficients": Dataset(np.ones(4), "m")})
    with pytest.raises(InputError, match="6 coefficients") as exc:
        load_ps(bad)
    assert exc.value.field == "coefficients"
    other = write_artifact(tmp_path / "other.h5", "track", {"theta": Dataset(np.ones(4), "rad")})
    with pytest.raises(InputError, match="expected fit-ps"):
        load_ps(other)


def test_non_periodic_ps_is_refused_with_the_tolerance_that_admits_it(cfg, tmp_path, ps_writer):
    ps = load_ps(ps_writer(tmp_path / "u.h5", periodic=False))
    dpos, dvel = ps.mismatch()
    assert abs(dpos) > 0.01
    with pytest.raises(InputError) as exc:
        GaitProblem(cfg, ps)
    msg = exc.value.message
    assert "PS(1) - PS(0)" in msg and "--ps-tolerance" in msg and str(tmp_path / "u.h5") in msg
    tol = float(msg.split("--ps-tolerance ")[1].split()[0])
    assert tol >= abs(dpos) / 2
    GaitProblem(cfg, ps, ps_tolerance=tol)              # admitted


def test_rate_mismatch_needs_tolerance_only_with_the_locked_rail(cfg, ps_fit):
    c = ps_fit(0.17)
    # add s^2 (1 - s)... a term with equal ends but unequal end slopes: 0.05 s (1 - s)
    c2 = c + np.array([0.0, 0.05, -0.05, 0, 0, 0])
    ps = PelvisPath(c2, 2.5, "unconstrained", "rate.h5")
    assert ps.mismatch()[0] == pytest.approx(0.0, abs=1e-12) and abs(ps.mismatch()[1]) > 0.09
    with pytest.raises(InputError, match="PS'\\(1\\) - PS'\\(0\\)"):
        GaitProblem(cfg, ps)
    GaitProblem(cfg, ps, impact="free_rail")


def test_ps_outside_rail_bounds_is_refused(cfg, ps_fit):
    ps = PelvisPath(ps_fit(0.45), 2.5, "periodic", "big.h5")
    with pytest.raises(InputError, match="outside the d_t bounds"):
        GaitProblem(cfg, ps)


def test_bad_options(cfg, ps_file):
    ps = load_ps(ps_file)
    with pytest.raises(InputError, match="unknown objective"):
        GaitProblem(cfg, ps, objective="speed")
    with pytest.raises(InputError, match="outside the config's step_time"):
        GaitProblem(cfg, ps, step_time=20.0)


def test_exact_formulation_rail_force_matches_full_dynamics(cfg, ps_file):
    """u2 from the third equation of motion drives the full model along the same motion."""
    prob = GaitProblem(cfg, load_ps(ps_file))
    f, full = prob.functions["f"], prob.functions["full"]
    z, u1, s, tf = np.array([-0.1, 0.2, 0.8, -0.4]), 2.0, 0.37, 1.3
    x6, uu, _ = (np.asarray(v).ravel() for v in full(z, u1, s, tf))
    xdot = np.asarray(prob.model.xdot(x6, uu)).ravel()
    np.testing.assert_allclose(np.asarray(f(z, u1, s, tf)).ravel(), xdot[[0, 1, 3, 4]], atol=1e-10)
    assert xdot[5] == pytest.approx(prob.ps(s, 2) / tf ** 2, abs=1e-10)


def test_tolerance_formulation_solves_within_the_band(cfg, tmp_path, ps_writer):
    ps = load_ps(ps_writer(tmp_path / "u.h5", periodic=False))
    prob = GaitProblem(cfg, ps, ps_tolerance=0.02)
    sol = GaitSolver(prob, 16).solve(0.3, checks=False)
    assert sol.feasible and sol.strike.valid
    dev = np.abs(sol.x[:, 2] - cfg.mount_offset - ps(sol.time / sol.t_f))
    assert dev.max() <= 0.02 + 1e-7
    # periodicity through the impact, d_t included
    x_plus = np.asarray(prob.model.impact(prob.impact_variant)(sol.x[-1])[0]).ravel()
    np.testing.assert_allclose(sol.x[0], x_plus, atol=1e-6)


def test_free_rail_gait(cfg, ps_file):
    # eq. (5) with valid strikes (no single-swing constraint, t_f <= 4 s): a free-rail gait exists
    fast = cfg.model_copy(update={"step_time": (0.2, 4.0)})
    prob = GaitProblem(fast, load_ps(ps_file), impact="free_rail", single_swing=False, objective="regularised")
    sol = GaitSolver(prob, 32).solve(0.3)
    assert sol.feasible and sol.strike.valid
    assert sol.local_defect < 1e-2                 # a real motion of the model, not of the transcription
    x_plus = np.asarray(prob.model.impact("free_rail")(sol.x[-1])[0]).ravel()
    np.testing.assert_allclose(sol.x[0], x_plus, atol=1e-6)


def test_initial_guess_is_the_papers(cfg, ps_file):
    prob = GaitProblem(cfg, load_ps(ps_file))
    x0, xf, tf = prob.initial_guess()
    np.testing.assert_allclose(x0, [-0.17, 0.34, 0.25, 1.45, 0.53, -0.39])
    np.testing.assert_allclose(xf, [0.34, -0.17, 0.25, 1.66, -3.25, -0.42])
    assert tf == pytest.approx(0.51 / 1.555)
