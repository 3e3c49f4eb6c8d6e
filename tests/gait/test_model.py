"""Walker model with the ``level`` pelvis (the paper's): docs/model.md reference values reference values and physics checks.

The other pelvis models are tested in test_pelvis_models.py."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from coretray_cli.gait.model import IMPACTS, WalkerModel, WalkerParams

PAPER = WalkerParams(M_t=1.089, m=0.544, r=1.0, a=0.5, pelvis="level")
X_REF = np.array([0.2, -0.3, 0.15, 1.2, -2.0, 0.4])
U_REF = np.array([3.0, -5.0])
X_IMPACT = np.array([0.150568, -0.150568, 0.2, 1.5, -2.0, 0.5])


@pytest.fixture(scope="module")
def model() -> WalkerModel:
    return WalkerModel(PAPER)


def _n(v) -> np.ndarray:
    return np.asarray(v, dtype=float).squeeze()


def _random_states(rng, n, d_range=(-0.1, 0.5)):
    q = np.column_stack([rng.uniform(-np.pi / 2, np.pi / 2, n), rng.uniform(-np.pi / 2, np.pi / 2, n),
                         rng.uniform(*d_range, n)])
    qd = rng.uniform(-5, 5, (n, 3))
    return q, qd


def test_reference_values(model):
    q, qd = X_REF[:3], X_REF[3:]
    np.testing.assert_allclose(_n(model.M(q)), [[1.769, -0.238702, 1.067293], [-0.238702, 0.136, 0],
                                                [1.067293, 0, 1.089]], atol=1e-6)
    np.testing.assert_allclose(_n(model.Cqd(q, qd)), [-0.521615, 0.187781, -0.311545], atol=1e-6)
    np.testing.assert_allclose(_n(model.C(q, qd)) @ qd, [-0.521615, 0.187781, -0.311545], atol=1e-6)
    np.testing.assert_allclose(_n(model.G(q)), [-3.712742, -0.788542, 0], atol=1e-6)
    np.testing.assert_allclose(_n(model.xdot(X_REF, U_REF)),
                               [1.2, -2, 0.4, 39.962117, 96.616299, -43.47082], atol=1e-5)
    np.testing.assert_allclose(_n(model.grf(X_REF, U_REF)), [1.298214, -3.183171], atol=1e-6)


@pytest.mark.parametrize("variant, expected", [
    ("locked_rail", [-0.150568, 0.150568, 0.2, 1.745389, 1.833692, 0.5]),
    ("free_rail", [-0.150568, 0.150568, 0.2, 2.999057, 4.228199, -0.982097]),
])
def test_impact_reference(model, variant, expected):
    x_plus = _n(model.impact(variant)(X_IMPACT)[0])
    np.testing.assert_allclose(x_plus, expected, atol=1e-5)


def test_prescribed_rail_matches_full_dynamics(model):
    """With d_t's motion prescribed, the legs move as under the rail force it implies."""
    xdot = _n(model.xdot(X_REF, U_REF))
    zdot, u2, _ = model.rail(X_REF[[0, 1, 3, 4]], U_REF[0], [X_REF[2], X_REF[5], xdot[5]])
    np.testing.assert_allclose(_n(zdot), xdot[[0, 1, 3, 4]], atol=1e-9)
    assert float(u2) == pytest.approx(U_REF[1], abs=1e-9)


def test_mass_matrix_spd_over_bounds(model):
    rng = np.random.default_rng(0)
    q, _ = _random_states(rng, 500)
    for qi in q:
        M = _n(model.M(qi))
        np.testing.assert_allclose(M, M.T, atol=1e-14)
        assert np.linalg.eigvalsh(M).min() > 1e-3


def test_mdot_minus_2c_is_skew(model):
    rng = np.random.default_rng(1)
    q, qd = _random_states(rng, 50)
    eps = 1e-6
    for qi, qdi in zip(q, qd):
        Mdot = (_n(model.M(qi + eps * qdi)) - _n(model.M(qi - eps * qdi))) / (2 * eps)
        S = Mdot - 2 * _n(model.C(qi, qdi))
        np.testing.assert_allclose(S, -S.T, atol=1e-7)
        np.testing.assert_allclose(_n(model.C(qi, qdi)) @ qdi, _n(model.Cqd(qi, qdi)), atol=1e-10)


def test_energy_conserved_unactuated(model):
    x0 = np.array([-0.2, 0.25, 0.1, 1.0, -0.5, 0.3])
    f = lambda t, x: _n(model.xdot(x, [0.0, 0.0]))
    sol = solve_ivp(f, (0, 1.5), x0, method="DOP853", rtol=1e-11, atol=1e-12, dense_output=True)
    E = np.array([float(model.energy(sol.sol(t))) for t in np.linspace(0, 1.5, 40)])
    assert np.ptp(sol.y[0]) > 0.5                        # it really moved
    assert np.abs(E - E[0]).max() < 1e-8 * abs(E[0])


def test_newton_ground_force_equals_constraint_force(model):
    rng = np.random.default_rng(2)
    q, qd = _random_states(rng, 40)
    for qi, qdi in zip(q, qd):
        x = np.concatenate([qi, qdi])
        u = rng.uniform(-100, 100, 2)
        np.testing.assert_allclose(_n(model.grf(x, u)), _n(model.constraint_force(x, u)), atol=1e-9)
    # static check: standing upright and still, the ground carries the weight
    F = _n(model.grf(np.zeros(6), [0, 0]))
    np.testing.assert_allclose(F, [0.0, PAPER.total_mass * PAPER.g], atol=1e-12)


def test_angular_momentum_balance_includes_the_rail_moment(model):
    """dH/dt about the stance foot = gravity's moment + M_t d_t (g + hip's vertical acceleration).

    The inputs are internal and the point foot carries no moment, but the rail through the hip
    is held horizontal (docs/model.md): it carries the moment d_t N_r of the mass's vertical load
    N_r = M_t (g + y_hip''), an external moment of the model. This is what lets a gait stand
    still with its centre of mass ahead of the stance foot while the mass travels.
    """
    import casadi as ca
    rng = np.random.default_rng(5)
    xs = ca.SX.sym("x", 6)
    us = ca.SX.sym("u", 2)
    xd = model.xdot(xs, us)
    Hdot = ca.Function("Hdot", [xs, us], [ca.jtimes(model.momentum_about_stance_foot(xs), xs, xd)])
    hip_y = model.hip(xs[:3])[1]
    hip_vy = ca.jtimes(hip_y, xs, xd)
    hip_ay = ca.Function("hip_ay", [xs, us], [ca.jtimes(hip_vy, xs, xd)])
    P = PAPER
    q, qd = _random_states(rng, 30)
    for qi, qdi in zip(q, qd):
        x = np.concatenate([qi, qdi])
        u = rng.uniform(-100, 100, 2)
        hip = _n(model.hip(qi))
        swing_foot = _n(model.swing_foot(qi))
        x_st = P.a * np.sin(qi[0])
        x_sw = swing_foot[0] + P.a * np.sin(qi[1])
        gravity = -P.g * (P.M_t * (hip[0] + qi[2]) + P.m * (x_st + x_sw))
        rail = P.M_t * qi[2] * (P.g + float(hip_ay(x, u)))
        assert float(Hdot(x, u)) == pytest.approx(gravity + rail, abs=1e-9 * (1 + abs(gravity) + abs(rail)))
    # with the mass over the hip the rail carries no moment: the usual point-foot balance
    x = np.array([0.1, -0.2, 0.0, 0.4, -1.0, 0.7])
    hip = _n(model.hip(x[:3]))
    x_sw = _n(model.swing_foot(x[:3]))[0] + P.a * np.sin(x[1])
    gravity = -P.g * (P.M_t * hip[0] + P.m * (P.a * np.sin(x[0]) + x_sw))
    assert float(Hdot(x, [3.0, -5.0])) == pytest.approx(gravity, abs=1e-9)


def _pre_impact_states(rng, n, d_t):
    out = []
    for _ in range(n):
        a = rng.uniform(0.05, 0.4)
        out.append(np.array([a, -a, d_t, rng.uniform(0.5, 2.5), rng.uniform(-3, -0.5), rng.uniform(-1, 1)]))
    return out


@pytest.mark.parametrize("variant", IMPACTS)
def test_impact_conserves_momentum_about_striking_foot_when_d_t_zero(model, variant):
    rng = np.random.default_rng(3)
    for xm in _pre_impact_states(rng, 10, 0.0):
        xp = _n(model.impact(variant)(xm)[0])
        H_before = float(model.momentum_about_swing_foot(xm))
        H_after = float(model.momentum_about_stance_foot(xp))
        assert H_after == pytest.approx(H_before, abs=1e-10)


@pytest.mark.parametrize("variant", IMPACTS)
def test_impact_laws_with_d_t_nonzero(model, variant):
    """What holds for d_t != 0: the rail's couple accounts for the change of momentum."""
    rng = np.random.default_rng(4)
    for xm in _pre_impact_states(rng, 10, 0.3):
        xp, impulse, v_sw, v_trail = (_n(v) for v in model.impact(variant)(xm))
        # new stance foot does not move; legs swap, d_t continuous
        assert np.abs(_n(model.swing_foot_velocity(xm)) - v_sw).max() < 1e-12
        assert xp[0] == xm[1] and xp[1] == xm[0] and xp[2] == xm[2]
        # old stance leg: only hip impulses act, so its momentum about the hip is kept
        assert float(model.swing_leg_momentum_about_hip(xp)) == pytest.approx(
            float(model.stance_leg_momentum_about_hip(xm)), abs=1e-10)
        # linear momentum changes by the ground impulse at the striking foot
        t, n = model.tangent, model.normal
        I_world = impulse[0] * t + impulse[1] * n
        dp = _n(model.linear_momentum(xp)) - _n(model.linear_momentum(xm))
        np.testing.assert_allclose(dp, I_world, atol=1e-10)
        # momentum about the striking foot changes by the moment d_t P_z of the rail's
        # impulse pair (P on the pelvis mass, -P at the hip), which is not collinear: the
        # couple that holds the rail horizontal is external to the walker
        P = PAPER.M_t * (_n(model.pelvis_velocity(xp)) - _n(model.pelvis_velocity(xm)))
        dH = float(model.momentum_about_stance_foot(xp)) - float(model.momentum_about_swing_foot(xm))
        assert abs(P[1]) > 1e-2                       # the rail impulse is not trivial here
        assert dH == pytest.approx(xm[2] * P[1], abs=1e-10)
        # the impact is plastic: kinetic energy is lost, never gained
        assert float(model.energy(xp)) <= float(model.energy(xm)) + 1e-12
        if variant == "locked_rail":
            assert xp[5] == pytest.approx(xm[5], abs=1e-12)
        else:
            assert P[0] == pytest.approx(0.0, abs=1e-10)   # no impulse along a free rail


def test_slope_frame():
    m = WalkerModel(WalkerParams(M_t=10, m=5, r=1, a=0.5, gamma=np.radians(3), pelvis="level"))
    g = np.radians(3)
    q = np.array([0.3 + g, -0.3 + g, 0.0])
    # q_st + q_sw = 2 gamma: swing foot on the slope, TL = 2 r sin(0.3) along it
    p = _n(m.swing_foot(q))
    assert p @ m.normal == pytest.approx(0.0, abs=1e-12)
    assert m.step_length(q) == pytest.approx(2 * np.sin(0.3), abs=1e-12)
    # standing upright and still, the ground force is the weight, resolved on the slope
    F = _n(m.grf(np.zeros(6), [0, 0]))
    W = m.p.total_mass * m.p.g
    np.testing.assert_allclose(F, [-W * np.sin(g), W * np.cos(g)], atol=1e-10)
