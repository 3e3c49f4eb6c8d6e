"""The pelvis models of docs/model.md, pelvis models: what holds the rail, and what that does to the walker.

``bisecting`` and ``torso`` have no external support: about the stance foot only gravity
has a moment, and the strike conserves the whole walker's angular momentum about the
striking foot. ``level`` is held by an external couple, which the model reports.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from coretray_cli.gait.model import IMPACTS, TorsoParams, WalkerModel, WalkerParams, max_step_length

TORSO = TorsoParams(m_T=1.0, l_T=0.3, J_T=0.03)
PARAMS = {
    "level": WalkerParams(M_t=1.089, m=0.544, r=1.0, a=0.5, pelvis="level"),
    "bisecting": WalkerParams(M_t=1.089, m=0.544, r=1.0, a=0.5, pelvis="bisecting"),
    "torso": WalkerParams(M_t=1.089, m=0.544, r=1.0, a=0.5, pelvis="torso", torso=TORSO),
}
FREE = ("bisecting", "torso")
X_REF = np.array([0.2, -0.3, 0.15, 1.2, -2.0, 0.4])
U_REF = np.array([3.0, -5.0])
X_IMPACT = np.array([0.150568, -0.150568, 0.2, 1.5, -2.0, 0.5])


@pytest.fixture(scope="module")
def models() -> dict[str, WalkerModel]:
    return {name: WalkerModel(p) for name, p in PARAMS.items()}


def _n(v) -> np.ndarray:
    return np.asarray(v, dtype=float).squeeze()


def _random_state(rng, model: WalkerModel, d=None):
    nq = model.nq
    q = rng.uniform(-1.2, 1.2, nq)
    q[-1] = rng.uniform(-0.1, 0.5) if d is None else d
    return np.concatenate([q, rng.uniform(-4, 4, nq)])


def _gravity_moment(model: WalkerModel, q) -> float:
    """-g sum m_i x_i about the stance foot (N m)."""
    P = _n(model.points(q))
    masses = model.geometry.masses
    return -model.p.g * sum(masses[k] * P[0, model.point_names.index(k)] for k in masses)


def _hdot(model: WalkerModel):
    x = ca.SX.sym("x", model.nx)
    u = ca.SX.sym("u", model.nu)
    xd = model.xdot(x, u)
    return ca.Function("Hdot", [x, u], [ca.jtimes(model.momentum_about_stance_foot(x), x, xd)])


def test_bisecting_reference_values(models):
    """docs/model.md reference values, bisecting pelvis."""
    m = models["bisecting"]
    q, qd = X_REF[:3], X_REF[3:]
    np.testing.assert_allclose(_n(m.M(q)), [[1.815539, -0.21237, 1.055146], [-0.21237, 0.142126, 0],
                                            [1.055146, 0, 1.089]], atol=1e-6)
    np.testing.assert_allclose(_n(m.Cqd(q, qd)), [-0.545334, 0.275601, -0.414105], atol=1e-6)
    np.testing.assert_allclose(_n(m.G(q)), [-4.512973, -1.588773, 0.533932], atol=1e-6)
    np.testing.assert_allclose(_n(m.xdot(X_REF, U_REF)), [1.2, -2, 0.4, 28.293638, 72.62515, -32.115459],
                               atol=1e-5)
    np.testing.assert_allclose(_n(m.grf(X_REF, U_REF)), [-1.474883, -6.472076], atol=1e-6)
    np.testing.assert_allclose(_n(m.G([0, 0, 0.4])), [-2.136618, -2.136618, 0], atol=1e-6)
    np.testing.assert_allclose(_n(models["level"].G([0, 0, 0.4])), [0, 0, 0], atol=1e-12)
    expected = {"locked_rail": [-0.150568, 0.150568, 0.2, 1.816925, 2.021343, 0.5],
                "free_rail": [-0.150568, 0.150568, 0.2, 3.471461, 5.008552, -1.449156]}
    for variant, xp_ref in expected.items():
        xp = _n(m.impact(variant)(X_IMPACT)[0])
        np.testing.assert_allclose(xp, xp_ref, atol=1e-5)
        assert float(m.momentum_about_swing_foot(X_IMPACT)) == pytest.approx(-2.991894525, abs=1e-6)
        assert float(m.momentum_about_stance_foot(xp)) == pytest.approx(-2.991894525, abs=1e-6)


@pytest.mark.parametrize("pelvis", FREE)
def test_no_external_moment_about_the_stance_foot(models, pelvis):
    """dH/dt + g sum m_i x_i = 0: the inputs and the mechanism are internal, the foot a pivot."""
    m = models[pelvis]
    Hdot = _hdot(m)
    rng = np.random.default_rng(11)
    for _ in range(25):
        x = _random_state(rng, m)
        assert abs(x[m.rail_index]) > 1e-3
        u = rng.uniform(-50, 50, m.nu)
        lhs = float(Hdot(x, u)) - _gravity_moment(m, x[: m.nq])
        assert abs(lhs) < 1e-9 * (1 + abs(float(Hdot(x, u))))


def test_level_support_moment_closes_the_balance(models):
    """level: the reported support moment is M_t d_t (g + y_hip'') and closes dH/dt."""
    m = models["level"]
    Hdot = _hdot(m)
    rng = np.random.default_rng(12)
    for _ in range(25):
        x = _random_state(rng, m)
        u = rng.uniform(-50, 50, m.nu)
        q, qd = x[:3], x[3:]
        qdd = _n(m.xdot(x, u))[3:]
        # hip's vertical acceleration by finite differences along the motion, independently
        eps = 1e-5
        y = lambda t: _n(m.hip(q + qd * t + 0.5 * qdd * t ** 2))[1]
        y_dd = (y(eps) - 2 * y(0.0) + y(-eps)) / eps ** 2
        tau = float(m.support_moment(q, qd, qdd))
        assert tau == pytest.approx(PARAMS["level"].M_t * q[2] * (m.p.g + y_dd), rel=1e-5, abs=1e-6)
        assert float(Hdot(x, u)) == pytest.approx(_gravity_moment(m, q) + tau, abs=1e-9 * (1 + abs(tau)))


@pytest.mark.parametrize("pelvis", PARAMS)
@pytest.mark.parametrize("variant", IMPACTS)
def test_strike_momentum(models, pelvis, variant):
    """At d_t = 0.2 the strike conserves the angular momentum about the striking foot (no external
    support); for level it changes by the moment of the rail's impulse pair."""
    m = models[pelvis]
    rng = np.random.default_rng(13)
    for _ in range(8):
        a = rng.uniform(0.05, 0.4)
        q = [a, -a] + ([rng.uniform(-0.3, 0.3)] if m.nq == 4 else []) + [0.2]
        xm = np.concatenate([q, rng.uniform(-3, 3, m.nq)])
        xp = _n(m.impact(variant)(xm)[0])
        before = float(m.momentum_about_swing_foot(xm))
        after = float(m.momentum_about_stance_foot(xp))
        if pelvis == "level":
            P = PARAMS["level"].M_t * (_n(m.pelvis_velocity(xp)) - _n(m.pelvis_velocity(xm)))
            assert after - before == pytest.approx(0.2 * P[1], abs=1e-10)
        else:
            assert after == pytest.approx(before, abs=1e-10)
        if variant == "free_rail":        # plastic, all constraints homogeneous: energy is lost
            assert float(m.energy(xp)) <= float(m.energy(xm)) + 1e-12
        else:                             # the rail's actuator keeps d_t_dot (it may do work)
            assert xp[m.nq + m.rail_index] == pytest.approx(xm[m.nq + m.rail_index], abs=1e-12)


@pytest.mark.parametrize("pelvis", PARAMS)
def test_power_balance(models, pelvis):
    """dE/dt = qd . B u: the inputs' power, nothing else (no support does work on a level rail either)."""
    m = models[pelvis]
    x = ca.SX.sym("x", m.nx)
    u = ca.SX.sym("u", m.nu)
    Edot = ca.Function("Edot", [x, u], [ca.jtimes(m.energy(x), x, m.xdot(x, u))])
    rng = np.random.default_rng(14)
    for _ in range(25):
        xv = _random_state(rng, m)
        uv = rng.uniform(-50, 50, m.nu)
        P = float(m.power(xv, uv))
        assert float(Edot(xv, uv)) == pytest.approx(P, abs=1e-9 * (1 + abs(P)))


@pytest.mark.parametrize("pelvis", FREE)
def test_mass_position_acts_on_the_legs(models, pelvis):
    """With the mass locked at d != 0 the legs accelerate differently from d = 0 (its weight has a
    lever arm); on the level rail the weight acts as if at the hip."""
    m = models[pelvis]
    nl = m.nq - 1
    z = np.concatenate([[0.15, -0.1] + [0.05] * (nl - 2), [0.8, -1.0] + [0.1] * (nl - 2)])
    uh = np.zeros(m.nu - 1)
    at0 = _n(m.rail(z, uh, [0.0, 0.0, 0.0])[0])
    at3 = _n(m.rail(z, uh, [0.3, 0.0, 0.0])[0])
    assert np.abs(at3[nl:] - at0[nl:]).max() > 0.1
    # level: the potential does not depend on d_t at all
    lvl = models["level"]
    np.testing.assert_allclose(_n(lvl.G([0.15, -0.1, 0.0])), _n(lvl.G([0.15, -0.1, 0.3])), atol=1e-12)


@pytest.mark.parametrize("pelvis", FREE)
def test_upright_with_mass_ahead_is_no_equilibrium(models, pelvis):
    """q = [0, 0, 0.4] (torso [0, 0, 0, 0.4]) at rest: the mass 0.4 m ahead of the hip pulls the walker
    over; on the level rail the support holds it (an equilibrium there)."""
    m = models[pelvis]
    x = np.zeros(m.nx)
    x[m.rail_index] = 0.4
    acc = _n(m.xdot(x, np.zeros(m.nu)))[m.nq:]
    assert np.abs(acc[:2]).max() > 0.5
    lvl = models["level"]
    np.testing.assert_allclose(_n(lvl.G([0, 0, 0.4])), 0.0, atol=1e-12)


def test_torso_mass_matrix_and_ground_force(models):
    """Torso: SPD mass matrix; Newton's ground force equals the extended model's constraint force."""
    m = models["torso"]
    rng = np.random.default_rng(15)
    for _ in range(20):
        x = _random_state(rng, m)
        M = _n(m.M(x[:4]))
        np.testing.assert_allclose(M, M.T, atol=1e-14)
        assert np.linalg.eigvalsh(M).min() > 1e-4
        u = rng.uniform(-50, 50, 3)
        np.testing.assert_allclose(_n(m.grf(x, u)), _n(m.constraint_force(x, u)), atol=1e-9)
    W = PARAMS["torso"].total_mass * 9.81
    np.testing.assert_allclose(_n(m.grf(np.zeros(8), np.zeros(3))), [0, W], atol=1e-12)


def test_max_step_length():
    assert max_step_length(1.0, np.pi / 2) == pytest.approx(2.0)
    assert max_step_length(1.0, np.radians(60), np.radians(3)) == pytest.approx(2 * np.sin(np.radians(57)))
