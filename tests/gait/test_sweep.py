"""The physical default on the bundled PS: the walker holds its own pelvis, the ball keeps its clock.

The default problem (bisecting pelvis, t_f = the PS's round trip, the ball's phase at the strike
free, one forward swing per step) is solved over the pipeline's step lengths, each gait re-checked
independently; then the torso model and the paper's externally supported variant. Also the sweep
helpers on stand-in solutions: the halving continuation of a failed warm start, and the rule by
which the second pass keeps an answer.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from coretray_cli.config.biped import load_biped
from coretray_cli.gait.problem import GaitProblem, Timing
from coretray_cli.gait.ps import load_ps
from coretray_cli.gait.stage import run_solve_gait
from coretray_cli.gait.solver import GaitSolution
from coretray_cli.gait.sweep import LOCALLY_INFEASIBLE, better, reach, secant_start
from gait_checks import check_gait

REPO = Path(__file__).resolve().parents[2]
SAMPLE_PS = REPO / "sample_runs/end_to_end/ps.h5"
#: step lengths of the tests (the pipeline's ten, 0.01-0.45 m, are `make full-pipeline`'s; the
#: 45 of 0.01:0.45:0.01 the benchmark's)
TLS = [0.25, 0.3, 0.35]


@pytest.fixture(scope="module")
def cfg():
    return load_biped(REPO / "configs/biped/paper.yaml")


@pytest.fixture(scope="module")
def sample_ps():
    if not SAMPLE_PS.exists():
        pytest.fail("the bundled sample PS is missing; make sample-data regenerates it")
    return load_ps(SAMPLE_PS)


@pytest.fixture(scope="module")
def default_run(cfg, sample_ps):
    return run_solve_gait(GaitProblem(cfg, sample_ps), TLS, n_intervals=32)


@pytest.mark.slow
def test_default_gaits_walk_at_the_balls_clock(default_run):
    """A gait with valid strikes and one crossing at every TL, at the ball's own round trip, with hip
    torques of a few N m, refined to local_defect <= 1e-3."""
    run = default_run
    prob = run.problem
    assert prob.pelvis_model == "bisecting" and prob.objective_name == "effort"
    assert [s.TL for s in run.solutions] == TLS and not run.elastic
    for sol in run.solutions:
        assert run.valid(sol), (sol.TL, sol.solver_status, sol.local_defect)
        assert sol.swing.crossings == 1 and sol.swing.forward_swings == 1
        assert sol.t_f == pytest.approx(prob.cycle_duration) and sol.time_scale == pytest.approx(1.0)
        assert 0.0 <= sol.s_0 < 1.0
        check_gait(prob, sol)
        assert np.abs(sol.u[:, 0]).max() < 5.0              # N m: a few, not the 100 N m bound
        assert sol.grf[:, 1].min() > 5.0                     # on the ground with margin
        assert np.all(sol.support_moment == 0.0)             # nothing outside holds the pelvis
    assert run.counts()["n_no_answer"] == 0


def test_paper_variant_stays_feasible(cfg, sample_ps):
    """--pelvis level --step-time free at TL = 0.3: the paper's re-timed, externally supported gait."""
    prob = GaitProblem(cfg, sample_ps, pelvis="level", timing=Timing("free"))
    run = run_solve_gait(prob, [0.3], n_intervals=32)
    sol = run.solutions[0]
    assert sol.feasible and run.valid(sol), sol.solver_status
    assert sol.time_scale != pytest.approx(1.0, abs=1e-3)      # re-timed
    assert run.attrs()["externally_supported"] and sol.support_peak() > 0.1
    # the support moment is the couple M_t d_t (g + y_hip'') at every sample
    mdl = prob.model
    for j in range(0, sol.x.shape[0], 7):
        q, qd, qdd = sol.x[j, :3], sol.x[j, 3:], sol.qdd[j]
        tau = float(mdl.support_moment(q, qd, qdd))
        hip = lambda t: float(mdl.hip(q + qd * t + 0.5 * qdd * t * t)[1])
        y_dd = (hip(1e-4) - 2 * hip(0.0) + hip(-1e-4)) / 1e-8
        assert sol.support_moment[j] == pytest.approx(tau, abs=1e-9)
        assert tau == pytest.approx(cfg.M_t * q[2] * (cfg.gravity + y_dd), abs=1e-4)


@pytest.mark.slow
def test_torso_gaits(cfg, sample_ps):
    """The tray on a torso: two hip torques hold the torso, the rail perpendicular to it."""
    prob = GaitProblem(cfg, sample_ps, pelvis="torso")
    run = run_solve_gait(prob, [0.3], n_intervals=32)
    for sol in run.solutions:
        ans = run.elastic.get(sol.TL)
        assert run.valid(sol) or (ans is not None and ans.found), sol.solver_status
        if run.valid(sol):
            check_gait(prob, sol)
            assert sol.x.shape[1] == 8 and sol.u.shape[1] == 3
            assert np.abs(sol.x[:, 2]).max() < np.pi / 2       # the torso stays up


def _stand_in(TL, feasible=True, valid=True, objective=1.0, n_intervals=64, status=None):
    status = status or ("Solve_Succeeded" if feasible else "Maximum_Iterations_Exceeded")
    sol = SimpleNamespace(TL=TL, feasible=feasible, physically_valid=valid and feasible, objective=objective,
                          via=[], n_intervals=n_intervals, solver_status=status, start=None, w=None, nodes=None)
    sol.starting = sol
    return sol


def test_reach_halves_the_step_until_warm_starts_work():
    """A stand-in solver whose warm starts converge only over steps of <= 10 mm, and cold starts never."""
    calls = []

    def solve(TL, warm_from, checks=True, restart=True, direct=True):
        calls.append((round(TL, 6), warm_from is None))
        ok = warm_from is not None and abs(TL - warm_from.TL) <= 0.01 + 1e-12
        return _stand_in(TL, feasible=ok)

    fake = SimpleNamespace(solve=solve, n_intervals=64)
    sol = reach(fake, 0.01, _stand_in(0.05))
    assert sol.feasible and sol.TL == 0.01 and sol.via == [0.04, 0.03, 0.02]
    # one cold try at the TL itself (without the slow direct fallback), none at the stepping stones
    assert [c for c in calls if c[1]] == [(0.01, True)]
    assert len(calls) <= 2 ** 3
    # a step that even two halvings cannot bridge stays failed, after at most 7 warm solves
    calls.clear()
    assert not reach(fake, 0.01, _stand_in(0.10)).feasible and len(calls) <= 8
    # a cold start is not continued
    calls.clear()
    assert not reach(fake, 0.01, None).feasible and calls == [(0.01, True)]


def test_reach_starts_afresh_where_the_family_ends():
    """Warm starts fail beyond a fold at 0.027 m; a cold start there finds the other family, and only a gait
    that passes the checks on the solver's own mesh is taken."""
    calls = []

    def solve(TL, warm_from, checks=True, restart=True, direct=True):
        calls.append((round(TL, 6), warm_from is None, direct))
        if warm_from is not None:
            return _stand_in(TL, feasible=TL > 0.027)
        return _stand_in(TL, objective=2.0, valid=TL != 0.02, n_intervals=64 if TL != 0.015 else 8)

    fake = SimpleNamespace(solve=solve, n_intervals=64)
    sol = reach(fake, 0.026, _stand_in(0.028))
    assert sol.feasible and sol.objective == 2.0 and sol.via == []
    assert calls == [(0.026, False, True), (0.026, True, False)]
    # a cold answer that fails the strike or swing checks, or stops on a coarse mesh, is not taken
    assert not reach(fake, 0.02, _stand_in(0.028)).feasible
    assert not reach(fake, 0.015, _stand_in(0.028)).feasible


def test_reach_takes_no_stepping_stones_past_a_local_infeasibility():
    """A warm start that ends locally infeasible (the family folds before the TL) is not continued by
    halving the step: one warm and one cold solve, the warm answer returned."""
    calls = []

    def solve(TL, warm_from, checks=True, restart=True, direct=True):
        calls.append((round(TL, 6), warm_from is None))
        if warm_from is None:
            return _stand_in(TL, feasible=False)
        return _stand_in(TL, feasible=False, status=LOCALLY_INFEASIBLE)

    fake = SimpleNamespace(solve=solve, n_intervals=64)
    sol = reach(fake, 0.01, _stand_in(0.02))
    assert not sol.feasible and sol.solver_status == LOCALLY_INFEASIBLE
    assert calls == [(0.01, False), (0.01, True)]


def _answer(TL, w, nodes, feasible=True):
    e = np.zeros(0)
    return GaitSolution(TL=TL, feasible=feasible, solver_status="Solve_Succeeded", iterations=1, solve_time_s=0.0,
                        t_f=1.0, objective=0.0, max_constraint_violation=0.0, local_defect=0.0, time=e, x=e, u=e,
                        grf=e, qdd=e, support_moment=e, d_des=e, step=e, strikes=[], swings=[], nodes=nodes,
                        w=np.asarray(w, float), lam_x=-np.asarray(w, float), lam_g=2 * np.asarray(w, float))


def test_secant_start_extrapolates_primal_and_dual_on_one_mesh():
    mesh = np.linspace(0, 1, 5)
    a, b = _answer(0.20, [1.0, 2.0], mesh), _answer(0.21, [1.5, 1.0], mesh)
    s = secant_start(b, a, 0.22)             # sweeping up: b at 0.21, a behind it at 0.20
    assert s.TL == 0.21 and s.start is None
    np.testing.assert_allclose(s.w, [2.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(s.lam_x, [-2.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(s.lam_g, [4.0, 0.0], atol=1e-12)
    # another mesh, an infeasible answer, a step ahead of more than twice the step behind, or a TL
    # back towards the answer behind: the neighbour as it is
    assert secant_start(b, _answer(0.20, [1.0, 2.0], np.linspace(0, 1, 6)), 0.22) is b
    assert secant_start(b, _answer(0.20, [1.0, 2.0], mesh, feasible=False), 0.22) is b
    assert secant_start(b, a, 0.24) is b
    assert secant_start(b, a, 0.205) is b
    # the refined neighbour's starting-mesh answer is the one moved
    fine = _answer(0.21, [9.0, 9.0], np.linspace(0, 1, 9))
    fine.start = b
    np.testing.assert_allclose(secant_start(fine, a, 0.22).w, [2.0, 0.0], atol=1e-12)


def test_better_prefers_feasible_then_valid_then_lower():
    old = _stand_in(0.3, objective=4.4)
    assert better(_stand_in(0.3, objective=2.3), old)
    assert not better(_stand_in(0.3, objective=4.39), old)          # within the 1 % margin
    assert not better(_stand_in(0.3, feasible=False, objective=1.0), old)
    assert better(_stand_in(0.3, objective=9.0), _stand_in(0.3, feasible=False))
    assert better(_stand_in(0.3, objective=9.0), _stand_in(0.3, valid=False, objective=2.0))
    assert not better(_stand_in(0.3, valid=False, objective=1.0), old)
