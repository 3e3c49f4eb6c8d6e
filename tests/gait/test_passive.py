"""Passive validation against Goswami, Espiau and Keramane (1997): M_h = 10, m = 5, a = b = 0.5, 3 deg."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from coretray_cli.config.biped import load_biped
from coretray_cli.gait.model import model_from_config
from coretray_cli.gait.passive import PassiveWalker
from coretray_cli.gait.problem import GaitProblem
from coretray_cli.gait.ps import PelvisPath
from coretray_cli.gait.solve import GaitSolver

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def cfg():
    return load_biped(REPO / "configs/biped/goswami.yaml")


@pytest.fixture(scope="module")
def walker(cfg):
    return PassiveWalker(model_from_config(cfg))


@pytest.fixture(scope="module")
def stable(walker):
    # start away from the answer: Newton on the Poincaré map must find it
    return walker.limit_cycle([-0.15, 0.255, 1.2, -0.5])


def test_stable_limit_cycle_matches_goswami(stable):
    assert stable is not None
    assert stable.period == pytest.approx(0.734, abs=2e-3)
    assert stable.step_length == pytest.approx(0.535, abs=2e-3)
    np.testing.assert_allclose(stable.x0, [-0.219, 0.323, 1.09, 0.377], atol=3e-3)
    print("stable gait Poincare eigenvalues:", stable.eigenvalues, "|.| =", np.abs(stable.eigenvalues))
    assert stable.stable and np.abs(stable.eigenvalues).max() < 0.7
    assert stable.residual < 1e-9


def test_stable_cycle_attracts(walker, stable):
    """A perturbed walker converges back to the cycle step by step."""
    y = stable.x0[[0, 2, 3]] + np.array([0.01, -0.03, 0.03])
    y_star = stable.x0[[0, 2, 3]]
    errs = []
    for _ in range(12):
        y = walker.poincare(y)
        errs.append(np.abs(y - y_star).max())
    assert errs[-1] < 0.05 * errs[0]


def test_unstable_short_period_gait_exists(walker):
    lc = walker.limit_cycle([-0.1, 0.2, 1.3, -1.0])
    assert lc is not None
    assert lc.period == pytest.approx(0.58, abs=5e-3)
    assert not lc.stable and np.abs(lc.eigenvalues).max() > 1.5
    print("unstable gait: period", lc.period, "step", lc.step_length, "|eig|", np.abs(lc.eigenvalues))


def test_swing_conserves_energy(walker, stable):
    """The unactuated swing with the rail locked at d_t = 0 keeps T + V."""
    t, z = walker.step(stable.x0)
    E = walker.model.energy
    x0 = np.array([*stable.x0[:2], 0, *stable.x0[2:], 0])
    x1 = np.array([*z[:2], 0, *z[2:], 0])
    assert float(E(x1)) == pytest.approx(float(E(x0)), rel=1e-9)


def test_collocation_recovers_the_passive_gait(cfg, stable):
    """Eq. (5) with PS = 0 at the passive gait's TL and t_f: the hip torque vanishes."""
    prob = GaitProblem(cfg, PelvisPath(np.zeros(6), float("nan"), "periodic", "zero"),
                       step_time=stable.period, single_swing=False, objective="regularised")
    sol = GaitSolver(prob, 30).solve(stable.step_length)
    assert sol.feasible and sol.strike.valid
    assert np.abs(sol.u[:, 0]).max() < 0.05            # N m, from discretisation error only
    np.testing.assert_allclose(sol.x[0, [0, 1, 3, 4]], stable.x0, atol=2e-3)
    assert sol.local_defect < 1e-5


def test_passive_gait_is_a_single_swing(walker, stable):
    """Goswami's gait passes the single-swing check: one forward swing, a late retraction."""
    from scipy.integrate import solve_ivp
    from coretray_cli.gait.solve import swing_check
    mdl = walker.model
    sol = solve_ivp(walker._rhs, (0.0, stable.period), stable.x0, dense_output=True, rtol=1e-10, atol=1e-10)
    z = sol.sol(np.linspace(0.0, stable.period, 400))
    x6 = np.array([[a, b, 0.0, c, d, 0.0] for a, b, c, d in z.T])
    foot = np.array([np.asarray(mdl.swing_foot(x[:3])).ravel() for x in x6])
    v = np.array([np.asarray(mdl.swing_foot_velocity(x)).ravel()[0] for x in x6])
    chk = swing_check(foot @ mdl.tangent, foot @ mdl.normal)
    assert chk.valid and chk.crossings == 1 and chk.forward_swings == 1
    # the constraint v (s_r - s) >= 0 holds with the retraction phase where v turns negative
    turn = np.argmax(v < 0)
    assert 0.9 < turn / len(v) < 1.0 and np.all(v[:turn] >= 0) and np.all(v[turn:] <= 0)
    # a compass walker without knees scuffs near mid-stance (a few mm here)
    assert -0.01 < chk.min_height < 0
