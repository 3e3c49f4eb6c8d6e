"""Passive gaits against an independent computation of Goswami's compass gait (3 deg slope).

The reference is written here from scratch: the compass gait's equations of motion typed in
(not derived by casadi), its heel strike by conservation of angular momentum (not the
extended-coordinate impulse model), the next strike by scipy's event location, the fixed
point by scipy's ``fsolve``. coretray's `passive-gait` must agree with it to 1e-6.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

from coretray_cli.config.biped import load_biped
from coretray_cli.gait.model import model_from_config
from coretray_cli.gait.passive import PassiveWalker, run_passive_gait
from coretray_cli.gait.problem import GaitProblem, Timing
from coretray_cli.gait.solver import GaitSolver

REPO = Path(__file__).resolve().parents[2]
M, m, r, a, g = 10.0, 5.0, 1.0, 0.5, 9.81
b = r - a
gam = np.radians(3.0)


def _accel(z):
    """Compass gait, stance angle q1 and swing angle q2 from the vertical (foot behind positive)."""
    q1, q2, w1, w2 = z
    M11, M12, M22 = (M + m) * r ** 2 + m * a ** 2, -m * r * b * np.cos(q1 - q2), m * b ** 2
    f1 = m * r * b * np.sin(q1 - q2) * w2 ** 2 + g * (M * r + m * a + m * r) * np.sin(q1)
    f2 = -m * r * b * np.sin(q1 - q2) * w1 ** 2 - m * g * b * np.sin(q2)
    return np.linalg.solve([[M11, M12], [M12, M22]], [f1, f2])


def _rhs(t, z):
    return np.r_[z[2:], _accel(z)]


def _points(q1, q2, w1, w2):
    hip, v_hip = r * np.array([np.sin(q1), np.cos(q1)]), r * w1 * np.array([np.cos(q1), -np.sin(q1)])
    st, v_st = a * np.array([np.sin(q1), np.cos(q1)]), a * w1 * np.array([np.cos(q1), -np.sin(q1)])
    sw = hip - b * np.array([np.sin(q2), np.cos(q2)])
    v_sw = v_hip - b * w2 * np.array([np.cos(q2), -np.sin(q2)])
    foot = hip - r * np.array([np.sin(q2), np.cos(q2)])
    return hip, v_hip, st, v_st, sw, v_sw, foot


def _cross(p, v):
    return p[0] * v[1] - p[1] * v[0]


def _impact(z):
    """Post-strike state by conservation of the whole walker's momentum about the striking foot and of
    the trailing leg's about the hip (linear in the two post-strike rates)."""
    q1, q2, w1, w2 = z
    hip, v_hip, st, v_st, sw, v_sw, foot = _points(q1, q2, w1, w2)
    H_all = M * _cross(hip - foot, v_hip) + m * _cross(st - foot, v_st) + m * _cross(sw - foot, v_sw)
    H_leg = m * _cross(st - hip, v_st)
    P1, P2 = q2, q1                                  # legs swap: the new stance leg is the old swing leg

    def momenta(W):
        W1, W2 = W
        # the new stance leg pivots at the old swing foot; positions are those before the strike
        hip_v = r * W1 * np.array([np.cos(P1), -np.sin(P1)])
        st_v = a * W1 * np.array([np.cos(P1), -np.sin(P1)])
        sw_v = hip_v - b * W2 * np.array([np.cos(P2), -np.sin(P2)])
        hip_p = foot + r * np.array([np.sin(P1), np.cos(P1)])
        st_p = foot + a * np.array([np.sin(P1), np.cos(P1)])
        sw_p = hip_p - b * np.array([np.sin(P2), np.cos(P2)])
        return np.array([M * _cross(hip_p - foot, hip_v) + m * _cross(st_p - foot, st_v)
                         + m * _cross(sw_p - foot, sw_v) - H_all, m * _cross(sw_p - hip_p, sw_v) - H_leg])

    A = np.column_stack([momenta([1, 0]) - momenta([0, 0]), momenta([0, 1]) - momenta([0, 0])])
    W = np.linalg.solve(A, -momenta([0, 0]))
    return np.array([P1, P2, *W])


def _step(z0):
    ev = lambda t, z: z[0] + z[1] - 2 * gam if t > 0.05 else 1.0
    ev.terminal, ev.direction = True, 1
    sol = solve_ivp(_rhs, (0, 3), z0, method="DOP853", rtol=1e-13, atol=1e-13, events=ev)
    return sol.t_events[0][0], sol.y_events[0][0]


def _section(y):
    z0 = np.array([y[0], 2 * gam - y[0], y[1], y[2]])
    T, zm = _step(z0)
    zp = _impact(zm)
    return zp[[0, 2, 3]], T, zm


def _reference(guess):
    y = fsolve(lambda y: _section(y)[0] - y, np.asarray(guess)[[0, 2, 3]], xtol=1e-13)
    _, T, zm = _section(y)
    J = np.empty((3, 3))
    for j in range(3):
        e = np.zeros(3)
        e[j] = 1e-6
        J[:, j] = (_section(y + e)[0] - _section(y - e)[0]) / 2e-6
    length = 2 * r * np.sin((zm[0] - zm[1]) / 2)          # q_st + q_sw = 2 gamma at the strike
    return np.array([y[0], 2 * gam - y[0], y[1], y[2]]), T, length, np.sort(np.abs(np.linalg.eigvals(J)))


GUESSES = {"stable": [-0.2, 0.305, 1.1, 0.4], "unstable": [-0.2, 0.305, 1.2, 0.7]}


@pytest.fixture(scope="module")
def cfg():
    return load_biped(REPO / "configs/biped/goswami.yaml")


@pytest.fixture(scope="module")
def run(cfg):
    return run_passive_gait(model_from_config(cfg), list(GUESSES.values()), seeds=False)


def test_both_cycles_found(run):
    assert len(run.cycles) == 2
    fast, slow = run.cycles                             # sorted by period
    assert not fast.stable and slow.stable
    assert slow.period == pytest.approx(0.734, abs=1e-3) and fast.period == pytest.approx(0.58, abs=5e-3)


@pytest.mark.parametrize("which", ["unstable", "stable"])
def test_cycle_matches_the_independent_computation(run, which):
    lc = run.cycles[0 if which == "unstable" else 1]
    x0, T, length, eig = _reference(np.round(lc.x0, 2))         # started 1e-2 away from ours
    np.testing.assert_allclose(lc.x0, x0, atol=1e-6)
    assert lc.period == pytest.approx(T, abs=1e-6)
    assert lc.step_length == pytest.approx(length, abs=1e-6)
    np.testing.assert_allclose(np.sort(np.abs(lc.eigenvalues)), eig, atol=1e-4)
    assert lc.residual < 1e-9


def test_known_values_of_goswami_walker(run):
    """docs/model.md: the stable gait's period 0.734 s, step 0.535 m, post-strike [-0.219, 0.323, 1.09, 0.377]."""
    slow = run.cycles[1]
    np.testing.assert_allclose(slow.x0, [-0.219, 0.323, 1.09, 0.377], atol=3e-3)
    assert slow.step_length == pytest.approx(0.535, abs=2e-3)
    assert np.abs(slow.eigenvalues).max() < 0.7 and np.abs(run.cycles[0].eigenvalues).max() > 1.5


def test_stable_cycle_attracts(cfg, run):
    """A perturbed walker converges back to the stable cycle step by step (event-located map)."""
    walker = PassiveWalker(model_from_config(cfg))
    y_star = run.cycles[1].x0[[0, 2, 3]]
    y = y_star + np.array([0.01, -0.03, 0.03])
    errs = []
    for _ in range(12):
        y = walker.poincare(y)
        errs.append(np.abs(y - y_star).max())
    assert errs[-1] < 0.05 * errs[0]


def test_collocation_recovers_the_passive_gait(cfg, run):
    """The gait problem with no tray (--ps none) at the passive gait's TL and t_f: the hip torque vanishes."""
    stable = run.cycles[1]
    prob = GaitProblem(cfg, None, timing=Timing(stable.period), single_swing=False, objective="regularised")
    sol = GaitSolver(prob, 30).solve(stable.step_length)
    assert sol.feasible and sol.strike.valid
    assert np.abs(sol.u[:, 0]).max() < 0.05            # N m, from discretisation error only
    np.testing.assert_allclose(sol.x[0, [0, 1, 3, 4]], stable.x0, atol=2e-3)


def test_passive_gait_is_a_single_swing(cfg, run):
    """Goswami's gait passes the single-swing check: one forward swing, a late retraction."""
    from coretray_cli.gait.checks import swing_check
    walker = PassiveWalker(model_from_config(cfg))
    mdl = walker.model
    t, z = walker.trajectory(run.cycles[1], 400)
    x6 = np.array([[p, q, 0.0, u, v, 0.0] for p, q, u, v in z])
    foot = np.array([np.asarray(mdl.swing_foot(x[:3])).ravel() for x in x6])
    chk = swing_check(foot @ mdl.tangent, foot @ mdl.normal)
    assert chk.valid and chk.crossings == 1 and chk.forward_swings == 1
    assert -0.01 < chk.min_height < 0              # a compass walker without knees scuffs near mid-stance
