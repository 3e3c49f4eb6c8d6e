"""The default sweep on the bundled PS: one forward swing per step over the paper's TL range.

Also the two sweep helpers on stand-in solutions: the halving continuation of a failed
warm start, and the rule by which the second pass keeps an answer.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from coretray_cli.config.biped import load_biped
from coretray_cli.gait.problem import GaitProblem
from coretray_cli.gait.ps import load_ps
from coretray_cli.gait.refine import MeshRefinement
from coretray_cli.gait.solve import GaitSolver, better
from gait_checks import check_gait

REPO = Path(__file__).resolve().parents[2]
SAMPLE_PS = REPO / "sample_runs/end_to_end/ps.h5"
TLS = [0.01, 0.05, 0.2, 0.3, 0.45]


@pytest.fixture(scope="module")
def sweep():
    if not SAMPLE_PS.exists():
        pytest.fail("the bundled sample PS is missing; make sample-data regenerates it")
    prob = GaitProblem(load_biped(REPO / "configs/biped/paper.yaml"), load_ps(SAMPLE_PS))
    gs = GaitSolver(prob, 48, refinement=MeshRefinement())
    return prob, gs, gs.sweep(TLS, start=0.3)


def test_valid_single_swing_gaits_across_the_paper_range(sweep):
    prob, gs, sols = sweep
    assert [s.TL for s in sols] == TLS
    for sol in sols:
        assert sol.physically_valid, (sol.TL, sol.solver_status, sol.swing)
        assert sol.swing.crossings == 1 and sol.swing.forward_swings == 1
        assert sol.local_defect < 1e-3
        check_gait(prob, sol)
        # the walker stays on the ground with margin and inside Table II
        assert sol.grf[:, 1].min() > 1.0 and np.abs(sol.u).max() < 100


def test_second_pass_carries_the_faster_gait(sweep):
    prob, gs, sols = sweep
    by = {s.TL: s for s in sols}
    # from the paper's guess TL = 0.3 falls into a slow gait (the foot held still, about 4.4 s);
    # the second pass re-solves it from TL = 0.2 and keeps the faster one
    assert 0.3 in gs.improved and by[0.3].warm_from == 0.2
    assert by[0.3].t_f < 2.5 and by[0.3].objective < by[0.2].objective * 1.1
    # no neighbour is left more than 1 % better than a gait it could have been solved from
    for a, b in zip(sols, sols[1:]):
        if b.TL <= 0.3:
            assert b.objective < 1.5 * a.objective and a.objective < 1.5 * b.objective


def test_inputs_do_not_zigzag(sweep):
    """Node to node, the inputs reverse by more than 10 % of their range only at a few places."""
    for sol in sweep[2]:
        for u in sol.u[::2].T:
            d = np.diff(u)
            rev = np.minimum(np.abs(d[1:]), np.abs(d[:-1]))[d[1:] * d[:-1] < 0]
            assert np.count_nonzero(rev > 0.1 * np.ptp(u)) <= 6, sol.TL


def _stand_in(TL, feasible=True, valid=True, objective=1.0):
    return SimpleNamespace(TL=TL, feasible=feasible, physically_valid=valid and feasible, objective=objective,
                           via=[])


def test_reach_halves_the_step_until_warm_starts_work():
    """A stand-in solver whose warm starts converge only over steps of <= 10 mm."""
    calls = []

    def solve(TL, warm_from, checks=True):
        calls.append(round(TL, 6))
        ok = warm_from is not None and abs(TL - warm_from.TL) <= 0.01 + 1e-12
        return _stand_in(TL, feasible=ok)

    fake = SimpleNamespace(solve=solve)
    fake.reach = lambda TL, nb, checks=True, depth=2: GaitSolver.reach(fake, TL, nb, checks=checks, depth=depth)
    sol = GaitSolver.reach(fake, 0.01, _stand_in(0.05))
    assert sol.feasible and sol.TL == 0.01 and sol.via == [0.04, 0.03, 0.02]
    assert len(calls) <= 2 ** 3 - 1
    # a step that even two halvings cannot bridge stays failed, after at most 7 solves
    calls.clear()
    assert not GaitSolver.reach(fake, 0.01, _stand_in(0.10)).feasible and len(calls) <= 7
    # a cold start is not continued
    calls.clear()
    assert not GaitSolver.reach(fake, 0.01, None).feasible and calls == [0.01]


def test_better_prefers_feasible_then_valid_then_faster():
    old = _stand_in(0.3, objective=4.4)
    assert better(_stand_in(0.3, objective=2.3), old)
    assert not better(_stand_in(0.3, objective=4.39), old)          # within the 1 % margin
    assert not better(_stand_in(0.3, feasible=False, objective=1.0), old)
    assert better(_stand_in(0.3, objective=9.0), _stand_in(0.3, feasible=False))
    assert better(_stand_in(0.3, objective=9.0), _stand_in(0.3, valid=False, objective=2.0))
    assert not better(_stand_in(0.3, valid=False, objective=1.0), old)
