"""The coupled walker's Lagrangian: conservation, power, the limits it must reduce to, the strike.

Each check compares the coupled model with an independent answer: its own energy along an
integrated swing, the bench model of simulate-tray (coretray_cli/tray/dynamics.py), the
compass walker of coretray_cli/gait/model.py, and the ball's own Newton-Euler equations.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from coretray_cli.config.biped import load_biped
from coretray_cli.config.tray import load_tray
from coretray_cli.coupled.model import (TILT_IMPACTS, BallParams, CoupledModel, TrayDesign, params_from_configs)
from coretray_cli.gait.model import WalkerModel
from coretray_cli.tray.dynamics import TrayDynamics

REPO = Path(__file__).resolve().parents[2]
PELVIS = ("level", "bisecting", "torso")
FREE = ("bisecting", "torso")


@pytest.fixture(scope="module")
def configs():
    return (load_biped(REPO / "configs/biped/paper.yaml"), load_tray(REPO / "configs/trays/hardware.yaml"))


@pytest.fixture(scope="module")
def models(configs):
    biped, tray = configs
    out = {}
    for pelvis in PELVIS:
        params, design = params_from_configs(biped, tray, pelvis)
        out[pelvis] = (CoupledModel(params), design.vector())
    return out


def _n(v) -> np.ndarray:
    return np.asarray(v, dtype=float).ravel()


def _state(model, rng, walker_scale=0.6, rate_scale=2.0):
    q = np.concatenate([rng.uniform(-walker_scale, walker_scale, model.nw),
                        [rng.uniform(-1.2, 1.2), rng.uniform(-0.3, 0.3)]])
    return np.concatenate([q, rng.uniform(-rate_scale, rate_scale, model.nq)])


def _along(model, p, f):
    """d/dt of a function of x along the model's flow: a casadi Function of (x, u)."""
    x, u = ca.SX.sym("x", model.nx), ca.SX.sym("u", model.nu)
    return ca.Function("d", [x, u], [ca.jtimes(f(x, p), x, model.xdot(x, u, p))])


def test_paper_walker_uses_the_ball_not_M_t(configs, models):
    biped, tray = configs
    model, p = models["bisecting"]
    assert model.p.walker.M_t == biped.pelvis_mass == 0.0
    assert model.p.total_mass == pytest.approx(2 * biped.m + tray.ball.mass)
    assert (model.nq, model.nu) == (4, 2) and (models["torso"][0].nq, models["torso"][0].nu) == (5, 3)
    # the mass matrix is symmetric positive definite and carries the rotor's N^2 J_r on phi
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = _state(model, rng)[: model.nq]
        M = np.asarray(model.M(q, p))
        np.testing.assert_allclose(M, M.T, atol=1e-15)
        assert np.linalg.eigvalsh(M).min() > 1e-3
    bare, _ = params_from_configs(biped, tray, "bisecting", with_motor=False)
    Mb = np.asarray(CoupledModel(bare).M(q, p))
    assert M[3, 3] - Mb[3, 3] == pytest.approx(264 ** 2 * tray.motor.rotor_inertia, rel=1e-12)


@pytest.mark.parametrize("pelvis", PELVIS)
def test_energy_conserved_over_a_swing(models, configs, pelvis):
    """c = 0, no inputs: T + V constant to 1e-9 J over 0.6 s (stiff-accurate CVODES)."""
    biped, tray = configs
    params, design = params_from_configs(biped, tray, pelvis, c=0.0)
    model, p = CoupledModel(params), design.vector()
    torso = [0.05] if pelvis == "torso" else []
    x0 = np.r_[-0.2, 0.3, torso, 0.5, -0.1, 1.1, 0.4, [0.2] if torso else [], -0.5, 0.3]
    x = ca.SX.sym("x", model.nx)
    ts = np.linspace(0.0, 0.6, 61)
    F = ca.integrator("F", "cvodes", {"x": x, "ode": model.xdot(x, np.zeros(model.nu), p)}, 0.0, ts,
                      {"abstol": 1e-13, "reltol": 1e-13, "max_num_steps": 100000})
    xs = np.asarray(F(x0=x0)["xf"])
    E = np.array([float(model.energy(xs[:, i], p)) for i in range(xs.shape[1])])
    assert np.ptp(xs[model.theta_index]) > 0.2            # the ball does roll
    assert np.abs(E - float(model.energy(x0, p))).max() < 1e-9


@pytest.mark.parametrize("pelvis", PELVIS)
def test_power_balance_with_damping_and_inputs(models, pelvis):
    """dE/dt = qd . B u - c thetadot^2 at random states and inputs."""
    model, p = models[pelvis]
    assert model.p.c == 0.01
    dE = _along(model, p, model.energy)
    rng = np.random.default_rng(5)
    for _ in range(30):
        x, u = _state(model, rng), rng.uniform(-5, 5, model.nu)
        expected = float(model.input_power(x, u, p)) - float(model.dissipation(x, p))
        assert float(dE(x, u)) == pytest.approx(expected, abs=1e-9)
    # the tilt torque's power is tau phidot, the hip's u1 (qd_sw - qd_st) for the two-leg models
    x, u = _state(model, rng), np.zeros(model.nu)
    u[-1] = 2.0
    assert float(model.input_power(x, u, p)) == pytest.approx(2.0 * x[model.nq + model.phi_index], rel=1e-14)


@pytest.mark.parametrize("tray_name", ["hardware", "fig3b_cosine_60", "fig3b_large_radius"])
@pytest.mark.parametrize("pelvis", PELVIS)
def test_walker_held_still_is_the_bench_model(configs, pelvis, tray_name):
    """Legs fixed, symmetric so the pelvis is level: the ball-tray rows are simulate-tray's (1e-12)."""
    biped, _ = configs
    tray = load_tray(REPO / f"configs/trays/{tray_name}.yaml")
    params, design = params_from_configs(biped, tray, pelvis)
    model, p = CoupledModel(params), design.vector()
    bench = TrayDynamics(tray)
    it, ip, nq = model.theta_index, model.phi_index, model.nq
    rng = np.random.default_rng(11)
    for _ in range(25):
        a = rng.uniform(-0.4, 0.4)
        walker = [a, -a] + ([0.0] if pelvis == "torso" else [])
        th, ph = rng.uniform(-1.3, 1.3), rng.uniform(-0.4, 0.4)
        thd, phd, phdd = rng.uniform(-3, 3, 3)
        q = np.r_[walker, th, ph]
        qd = np.zeros(nq)
        qd[it], qd[ip] = thd, phd
        x = np.r_[q, qd]
        # theta's row with the walker still gives thetaddot; phi's row the torque on the tray
        M = np.asarray(model.M(q, p))
        h = _n(model.Cqd(q, qd, p)) + _n(model.G(q, p))
        thdd = -(M[it, ip] * phdd + h[it] + params.c * thd) / M[it, it]
        ref = float(bench.theta_ddot(th, thd, ph, phd, phdd, params.c))
        assert thdd == pytest.approx(ref, rel=1e-12, abs=1e-12)
        qdd = np.zeros(nq)
        qdd[it], qdd[ip] = thdd, phdd
        r = _n(model.residual(x, qdd, np.zeros(model.nu), p))
        assert abs(r[it]) < 1e-12
        tau = r[ip]                                             # with u = 0 the phi row is the torque it needs
        tau_tray = tau - params.reflected_inertia * phdd        # less what spins the rotor
        assert tau_tray == pytest.approx(float(bench.tilt_torque(th, thd, thdd, ph, phd, phdd)),
                                         rel=1e-12, abs=1e-12)
        # and the ball is where the bench puts it, shifted to the hip and the mount
        hip = _n(model.hip(q))
        offset = np.array([hip[0] + design.mount, 0.0, hip[1]])
        np.testing.assert_allclose(_n(model.ball_position(q, p)) - offset,
                                   bench.geometry.ball_center_world(th, ph)[0], atol=1e-15)


@pytest.mark.parametrize("pelvis", PELVIS)
def test_massless_ball_leaves_the_compass_walker(configs, pelvis):
    """Ball mass 0: the walker's rows are the compass walker's with its mass locked at the hip."""
    biped, tray = configs
    params, design = params_from_configs(biped, tray, pelvis)
    P = dataclasses.replace(params, ball=BallParams(0.0, params.ball.R_B, params.ball.K),
                            walker=dataclasses.replace(params.walker, M_t=1.089))
    model, p = CoupledModel(P), design.vector()
    compass = WalkerModel(P.walker)                  # d_t = 0: the pelvis mass sits at the hip
    nw, legs = model.nw, compass.geometry.legs
    rng = np.random.default_rng(2)
    for _ in range(20):
        x = _state(model, rng, walker_scale=1.2, rate_scale=4.0)
        q, qd = x[: model.nq], x[model.nq:]
        qw = np.r_[q[:nw], 0.0]
        qdw = np.r_[qd[:nw], 0.0]
        M, Mc = np.asarray(model.M(q, p)), np.asarray(compass.M(qw))
        np.testing.assert_allclose(M[:nw, :nw], Mc[np.ix_(legs, legs)], atol=1e-13)
        np.testing.assert_allclose(M[:nw, nw:], 0.0, atol=1e-15)
        h = _n(model.Cqd(q, qd, p)) + _n(model.G(q, p))
        hc = _n(compass.Cqd(qw, qdw)) + _n(compass.G(qw))
        np.testing.assert_allclose(h[:nw], hc[legs], atol=1e-12)
        # the legs' accelerations under the same hip torque(s)
        uh = rng.uniform(-5, 5, model.nu - 1)
        qdd_w = np.linalg.solve(M[:nw, :nw], model.B[:nw, :-1] @ uh - h[:nw])
        zdot, _, _ = compass.rail(np.r_[q[:nw], qd[:nw]], uh, [0.0, 0.0, 0.0])
        np.testing.assert_allclose(qdd_w, _n(zdot)[nw:], rtol=1e-10, atol=1e-10)
        # and the ground force is the compass walker's
        qdd = np.r_[qdd_w, 0.0, 0.0]
        np.testing.assert_allclose(_n(model.grf_qdd(q, qd, qdd, p)),
                                   _n(compass.grf_qdd(qw, qdw, np.r_[qdd_w, 0.0])), atol=1e-10)


@pytest.mark.parametrize("pelvis", PELVIS)
def test_angular_momentum_balance_about_the_stance_foot(models, pelvis):
    """dH/dt = -g M x_com + tau_s; tau_s from the ball's own Newton-Euler equations (level), 0 otherwise."""
    model, p = models[pelvis]
    dH = _along(model, p, model.momentum_about_stance_foot)
    g, Mtot = model.p.walker.g, model.p.total_mass
    rng = np.random.default_rng(8)
    taus = []
    for _ in range(30):
        x, u = _state(model, rng), rng.uniform(-5, 5, model.nu)
        q, qd = x[: model.nq], x[model.nq:]
        qdd = _n(model.xdot(x, u, p))[model.nq:]
        tau_s = float(model.support_moment(q, qd, qdd, p))
        taus.append(tau_s)
        gravity = -g * Mtot * _n(model.com(q, p))[0]
        assert float(dH(x, u)) == pytest.approx(gravity + tau_s, abs=1e-9)
    if pelvis == "level":
        assert np.abs(taus).max() > 1.0                  # a real support: newtons-metres, not roundoff
    else:
        assert np.abs(taus).max() == 0.0


@pytest.mark.parametrize("variant", TILT_IMPACTS)
@pytest.mark.parametrize("pelvis", PELVIS)
def test_strike(models, pelvis, variant):
    """The extended-coordinate strike: swing foot stopped, ball rolling, momentum about the foot."""
    model, p = models[pelvis]
    impact = model.impact(variant)
    rng = np.random.default_rng(4)
    it, ip, nq = model.theta_index, model.phi_index, model.nq
    for _ in range(10):
        a = rng.uniform(0.1, 0.3)                         # both feet on level ground
        walker = [a, -a] + ([rng.uniform(-0.3, 0.3)] if pelvis == "torso" else [])
        q = np.r_[walker, rng.uniform(-1.2, 1.2), rng.uniform(-0.3, 0.3)]
        qd = np.r_[rng.uniform(0.5, 2.0), rng.uniform(-3.0, 0.0),
                   [rng.uniform(-1, 1)] if pelvis == "torso" else [], rng.uniform(-2, 2, 2)]
        x = np.r_[q, qd]
        xp, impulse, v_sw, v_trail, tilt = (_n(v) for v in impact(x, p))
        np.testing.assert_allclose(xp[:nq], _n(model.relabel(q)), atol=0)        # positions kept
        # the striking foot stops: relative to the trailing foot it moves at minus that foot's velocity
        qd_plus_old_labels = _n(model.relabel(xp[nq:]))
        np.testing.assert_allclose(_n(model.swing_foot_velocity(np.r_[q, qd_plus_old_labels])), -v_trail,
                                   atol=1e-12)
        if variant == "locked_tilt":
            assert xp[nq + ip] == pytest.approx(qd[ip], abs=1e-14)
            assert abs(tilt[0]) > 1e-4                   # the gearbox holds the tray through the strike
        else:
            assert tilt[0] == 0.0
            assert abs(xp[nq + ip] - qd[ip]) > 1e-4      # the tray, free, takes a jump in tilt rate
        assert xp[nq + it] != pytest.approx(qd[it], abs=1e-6)      # the ball's rate jumps with the hip's
        H_before = float(model.momentum_about_swing_foot(x, p))
        H_after = float(model.momentum_about_stance_foot(xp, p))
        if pelvis in FREE:
            assert H_after == pytest.approx(H_before, abs=1e-10)
        else:                                            # the level tray's support takes an impulse
            assert abs(H_after - H_before) > 1e-4


def test_design_vector_changes_the_tray(configs):
    """R, the mount and the alpha coefficients are parameters of the same functions."""
    biped, tray = configs
    params, design = params_from_configs(biped, tray, "bisecting", alpha_terms=3)
    model = CoupledModel(params)
    assert model.np == 5 and design.alpha == pytest.approx((np.radians(30), 0.0, 0.0))
    q = np.array([0.1, -0.2, 0.4, -0.1])
    other = TrayDesign(R=0.3, mount=0.1, alpha=(0.5, 0.1, -0.05))
    hip = _n(model.hip(q))
    rb = _n(model.ball_position(q, other.vector()))
    psi = -0.05                                      # (q_st + q_sw) / 2
    # along the pelvis: mount + R sin(theta), the bisecting pelvis pitched by psi
    along = (rb[0] - hip[0]) * np.cos(psi) - (rb[2] - hip[1]) * np.sin(psi)
    assert along == pytest.approx(0.1 + 0.3 * np.sin(0.4), abs=1e-14)
    assert float(model.alpha(0.4, other.vector())) == pytest.approx(0.5 + 0.1 * np.cos(0.4) - 0.05 * np.cos(0.8))
    M1, M2 = np.asarray(model.M(q, design.vector())), np.asarray(model.M(q, other.vector()))
    assert M2[2, 2] > M1[2, 2]                       # a larger R: more inertia along the path
