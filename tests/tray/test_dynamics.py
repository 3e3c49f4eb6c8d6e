"""Ball-tray dynamics by AD against the corrected paper terms and docs/model.md, reference values."""

from __future__ import annotations

import copy
import math

import casadi as ca
import numpy as np
import pytest

from coretray_cli.config.tray import TrayConfig
from coretray_cli.tray.dynamics import TrayDynamics, tray_dynamics
from coretray_cli.tray.geometry import TrayPath
from tray_data import base_tray

BASE = base_tray()


def make_cfg(alpha=None, **tray):
    data = copy.deepcopy(BASE)
    if alpha is not None:
        data["tray"]["alpha"] = alpha
    data["tray"].update(tray)
    return TrayConfig.model_validate(data)


STATES = [(0.7, -0.12), (-1.1, 0.3), (0.0, 0.0), (0.25, -0.5), (1.3, 0.05)]


def _velocity_coefficients(dyn, theta, phi):
    """C of the paper: h(q, qdot) = C @ (thetadot^2, phidot^2, thetadot phidot)."""
    def h(a, b):
        return np.asarray(dyn.terms([theta, phi], [a, b])[1]).ravel()
    c_tt, c_pp = h(1.0, 0.0), h(0.0, 1.0)
    c_tp = h(1.0, 1.0) - c_tt - c_pp
    return np.column_stack([c_tt, c_pp, c_tp])


@pytest.mark.parametrize("theta, phi", STATES)
def test_alpha_zero_reproduces_corrected_paper_terms(theta, phi):
    cfg = make_cfg({"value_deg": 0})
    dyn = TrayDynamics(cfg)
    m, R, h, R_B, K, g = 1.1, 0.2, 0.05, 0.05715, cfg.ball.K, 9.81
    M, _, G = (np.asarray(v) for v in dyn.terms([theta, phi], [0.0, 0.0]))
    s, c = math.sin(theta), math.cos(theta)
    # eq. (2) with the corrections of docs/model.md, tray (alpha = 0: sec = 1)
    M11 = m * R ** 2 * (R_B ** 2 + K ** 2) / R_B ** 2
    M12 = m * R * (K ** 2 + h * R_B) * s / R_B        # sign flipped against the print
    M22 = m * (h ** 2 + K ** 2 + R ** 2 + 2 * R ** 2 * c + R ** 2 * c ** 2)
    np.testing.assert_allclose(M, [[M11, M12], [M12, M22]], rtol=0, atol=1e-12)
    # eq. (3): C acting on (thetadot^2, phidot^2, thetadot phidot)
    C = _velocity_coefficients(dyn, theta, phi)
    C11 = 0.0                                          # alpha' = 0
    C12 = m * R ** 2 * (1 + c) * s
    C13 = 0.0
    C21 = m * R * (K ** 2 + h * R_B) * c / R_B         # sign flipped like M12
    C22 = 0.0
    C23 = -m * R ** 2 * s ** 3 / math.sin(theta / 2) ** 2 if theta != 0 else 0.0
    np.testing.assert_allclose(C, [[C11, C12, C13], [C21, C22, C23]], rtol=0, atol=1e-12)
    # G: G1 = -m g R sin(theta) sin(phi); G21 with sin(phi) (printed sin(theta)) and g
    G1 = -m * g * R * s * math.sin(phi)
    G2 = m * g * (R * R_B * math.cos(phi) + R * R_B * c * math.cos(phi)
                  - h * R_B * math.sin(phi)) / R_B
    np.testing.assert_allclose(G.ravel(), [G1, G2], rtol=0, atol=1e-12)


@pytest.mark.parametrize("theta, phi", STATES)
def test_varying_alpha_terms_match_model_md(theta, phi):
    a0, a1 = 0.2, 0.6   # alpha = 0.2 + 0.6 cos(theta)
    cfg = make_cfg({"coefficients": [a0, a1]})
    dyn = TrayDynamics(cfg)
    m, R, h, R_B, K = 1.1, 0.2, 0.05, 0.05715, cfg.ball.K
    al, dal = a0 + a1 * math.cos(theta), -a1 * math.sin(theta)
    sec, tan = 1 / math.cos(al), math.tan(al)
    M = np.asarray(dyn.terms([theta, phi], [0.0, 0.0])[0])
    M11 = m * R ** 2 * (R_B ** 2 + K ** 2 * sec ** 2) / R_B ** 2
    M12 = m * R * math.sin(theta) * (h + K ** 2 * sec / R_B)
    np.testing.assert_allclose(M[0, 0], M11, atol=1e-12)
    np.testing.assert_allclose(M[0, 1], M12, atol=1e-12)
    C = _velocity_coefficients(dyn, theta, phi)
    # the paper's C11, and dM12/dtheta including the sec(alpha) derivative the paper omits
    C11 = K ** 2 * m * R ** 2 * sec ** 2 * tan * dal / R_B ** 2
    C21 = m * R * (math.cos(theta) * (h + K ** 2 * sec / R_B)
                   + math.sin(theta) * K ** 2 * sec * tan * dal / R_B)
    np.testing.assert_allclose(C[0, 0], C11, atol=1e-12)
    np.testing.assert_allclose(C[1, 0], C21, atol=1e-12)


def test_model_md_reference_values():
    cfg = make_cfg()
    dyn = tray_dynamics(cfg)
    th, thd, ph, phd, phdd = 0.7, -1.3, -0.12, 0.4, 2.0
    np.testing.assert_allclose(dyn.mass_matrix(th, ph),
                               [[0.06746667, 0.01082751], [0.01082751, 0.14123248]],
                               rtol=0, atol=5e-9)  # printed to 8 decimals
    thdd = dyn.theta_ddot_num(th, thd, ph, phd, phdd, 0.02)[0]
    assert thdd == pytest.approx(-2.52126037, rel=1e-8)
    tau = dyn.tilt_torque_num(th, thd, thdd, ph, phd, phdd)[0]
    assert tau == pytest.approx(4.17499929, rel=1e-8)
    pos = dyn.geometry.ball_center_world([th], [ph])[0]
    np.testing.assert_allclose(pos, [0.12884354, 0.35641572, 0.00738580], rtol=0, atol=5e-9)
    assert dyn.energy_num(th, thd, ph, phd)[0] == pytest.approx(0.14237781, rel=1e-7)
    assert dyn.small_oscillation_omega(math.radians(-8)) == pytest.approx(2.10998258, rel=1e-8)


def test_equations_satisfy_lagrange_by_finite_differences():
    """d/dt dT/dqdot - dL/dq along a trajectory equals M qddot + h + G (independent check)."""
    dyn = tray_dynamics(make_cfg({"formula": "0.5 + 0.2*cos(theta) - 0.05*theta**2"}))
    q, qd, qdd = np.array([0.4, -0.2]), np.array([1.1, 0.3]), np.array([-0.7, 1.9])
    M, hv, G = (np.asarray(v).squeeze() for v in dyn.terms(q, qd))
    lhs = M @ qdd + hv + G
    qs, qds = ca.SX.sym("q", 2), ca.SX.sym("qd", 2)
    T, V = dyn.energy(qs, qds)
    L = T - V
    p_fun = ca.Function("p", [qs, qds], [ca.gradient(L, qds)])
    dLdq = ca.Function("dLdq", [qs, qds], [ca.gradient(L, qs)])
    eps = 1e-6
    dpdt = (np.asarray(p_fun(q + eps * qd + 0.5 * eps ** 2 * qdd, qd + eps * qdd))
            - np.asarray(p_fun(q - eps * qd + 0.5 * eps ** 2 * qdd, qd - eps * qdd))).ravel() / (2 * eps)
    rhs = dpdt - np.asarray(dLdq(q, qd)).ravel()
    np.testing.assert_allclose(lhs, rhs, rtol=1e-7, atol=1e-9)


def test_any_path_works_through_the_interface():
    class Ellipse(TrayPath):
        def point(self, theta):
            return ca.vertcat(0.25 * ca.sin(theta), 0.15 * (1 + ca.cos(theta)))

    cfg = make_cfg()
    dyn = TrayDynamics(cfg, path=Ellipse())
    th = 0.3
    M = dyn.mass_matrix(th, 0.0)
    dp = np.array([0.25 * math.cos(th), -0.15 * math.sin(th)])
    sec = 1 / math.cos(math.radians(30))
    expect = 1.1 * dp @ dp * (1 + cfg.ball.K ** 2 * sec ** 2 / 0.05715 ** 2)
    assert M[0, 0] == pytest.approx(expect, rel=1e-13)


def test_dynamics_are_cached_per_design_and_ignore_damping():
    a = tray_dynamics(make_cfg())
    assert tray_dynamics(make_cfg()) is a
    data = copy.deepcopy(BASE)
    data["damping"]["c"] = 0.5
    assert tray_dynamics(TrayConfig.model_validate(data)) is a
    assert tray_dynamics(make_cfg(R=0.3)) is not a
