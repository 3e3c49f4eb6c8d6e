"""One forward swing per step: the check, the constraint, and the default gait of the sample PS."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from coretray_cli.config.biped import load_biped
from coretray_cli.gait.checks import swing_check
from coretray_cli.gait.collocation import HermiteSimpson
from coretray_cli.gait.problem import SWING_RELAXATION, GaitProblem, Timing
from coretray_cli.gait.ps import load_ps
from coretray_cli.gait.solver import GaitSolver

REPO = Path(__file__).resolve().parents[2]
SAMPLE_PS = REPO / "sample_runs/end_to_end/ps.h5"


@pytest.fixture(scope="module")
def cfg():
    return load_biped(REPO / "configs/biped/paper.yaml")


@pytest.fixture(scope="module")
def sample_ps():
    if not SAMPLE_PS.exists():
        pytest.fail("the bundled sample PS is missing; make sample-data regenerates it")
    return load_ps(SAMPLE_PS)


@pytest.fixture(scope="module")
def default_gait(cfg, sample_ps):
    """The default problem at TL = 0.3 m on the sample PS."""
    prob = GaitProblem(cfg, sample_ps)
    solver = GaitSolver(prob, 32)
    return prob, solver, solver.solve(0.3)


def test_swing_check_counts_crossings_and_swings():
    s = np.linspace(0.0, 1.0, 401)
    h = np.full_like(s, 0.05)
    # straight forward swing from -TL to TL
    ok = swing_check(-0.3 + 0.6 * s, h)
    assert ok.valid and (ok.crossings, ok.forward_swings) == (1, 1) and ok.backward_travel == 0.0
    # overshoot and a 5 cm late retraction: still one swing
    x = -0.3 + 0.65 * np.sin(0.5 * np.pi * np.clip(s / 0.9, 0, 1))
    x[s > 0.9] = 0.35 - 0.05 * (s[s > 0.9] - 0.9) / 0.1
    r = swing_check(x, h)
    assert r.valid and r.backward_travel == pytest.approx(0.05, abs=1e-9)
    # the reported bug: q_sw 0.15 -> 1.0 -> -0.85 -> 0.9 -> -0.85 -> -0.15 rad, q_st ~ 0
    knots = np.array([0.15, 1.0, -0.85, 0.9, -0.85, -0.15])
    q_sw = np.interp(s, np.linspace(0, 1, 6), knots)
    q_st = -0.15 + 0.3 * s
    x = np.sin(q_st) - np.sin(q_sw)
    bad = swing_check(x, np.cos(q_st) - np.cos(q_sw))
    assert not bad.valid and bad.crossings == 3 and bad.forward_swings == 2 and bad.backward_travel > 2.0
    # a wind-up (the foot lifted back first), one forward swing, a retraction: one swing
    x = np.interp(s, [0.0, 0.3, 0.9, 1.0], [-0.3, -0.9, 0.35, 0.3])
    up = swing_check(x, h)
    assert up.valid and (up.crossings, up.forward_swings) == (1, 1)
    assert up.backward_travel == pytest.approx(0.65, abs=1e-9)
    # a wiggle below the travel tolerance is no second swing
    wig = -0.3 + 0.6 * s + 0.004 * np.sin(40 * np.pi * s)
    assert swing_check(wig, h).forward_swings == 1


def test_decision_vector_carries_the_extras(cfg, sample_ps):
    prob = GaitProblem(cfg, sample_ps)
    tr = HermiteSimpson(8).transcribe(prob)
    npt = 17
    X = np.arange(npt * 4, dtype=float).reshape(1, npt, 4)
    U = np.arange(npt * 2, dtype=float).reshape(1, npt, 2)          # hip torque, rail force
    A = -np.arange(npt * 2, dtype=float).reshape(1, npt, 2)
    e = np.array([0.4, 0.1, 0.9])                       # s_0, s_a, s_r
    w = tr.pack(X, U, 2.5, e, A)
    assert w.size == tr.nlp["x"].shape[0] == tr.lbx.size
    X2, U2, A2, tf, e2 = tr.unpack(w)
    assert np.array_equal(X2, X) and np.array_equal(U2, U) and np.array_equal(A2, A) and tf == 2.5
    assert np.array_equal(e2, e)
    # t_f fixed at the cycle; s_0 free over a range that lets a warm start cross the wrap; s_a, s_r in [0, 1]
    np.testing.assert_array_equal(tr.lbx[-4:], [sample_ps.cycle_duration, -1.0, 0.0, 0.0])
    np.testing.assert_array_equal(tr.ubx[-4:], [sample_ps.cycle_duration, 2.0, 1.0, 1.0])
    off = HermiteSimpson(8).transcribe(GaitProblem(cfg, sample_ps, single_swing=False))
    assert off.nlp["x"].shape[0] == w.size - 2


def test_default_gait_swings_forward_once(default_gait, cfg):
    prob, solver, sol = default_gait
    assert sol.feasible and sol.strike.valid, sol.solver_status
    assert sol.swing.valid and sol.swing.crossings == 1 and sol.swing.forward_swings == 1
    assert sol.physically_valid
    # recheck the constraint from the model: back (if at all) until s_a, forward until s_r, then back
    mdl = prob.model
    s_a, s_r = sol.w[-2], sol.w[-1]
    assert 0.0 <= s_a <= s_r <= 1.0
    s = sol.time / sol.t_f
    v = np.array([np.asarray(mdl.swing_foot_velocity(x)).ravel()[0] for x in sol.x])
    assert np.all(v * (s - s_a) * (s_r - s) >= -SWING_RELAXATION - 1e-8)
    x_sw = np.array([np.asarray(mdl.swing_foot(x[:3])).ravel()[0] for x in sol.x])
    assert x_sw[0] == pytest.approx(-0.3, abs=1e-6) and x_sw[-1] == pytest.approx(0.3, abs=1e-6)
    assert np.count_nonzero(np.diff(np.sign(x_sw))) == 1


def test_multi_swing_gait_of_eq5_is_detected(cfg, sample_ps):
    """Without the constraint, a 4 s step of the paper's variant lets the leg swing back and forth."""
    prob = GaitProblem(cfg, sample_ps, pelvis="level", timing=Timing(4.0, 0.0), single_swing=False,
                       objective="regularised")
    sol = GaitSolver(prob, 50).solve(0.3, checks=False)
    assert sol.feasible and sol.strike.valid
    assert not sol.swing.valid and sol.swing.crossings >= 3
    assert not sol.physically_valid
