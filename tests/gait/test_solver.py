"""Gait solutions: feasible, physically valid, accurate; warm starts, reproducibility, failures.

These tests solve the paper's variant (level pelvis, t_f free, path phase 0) of eq. (5) with the
valid-strike constraints but without the single-swing one, where a PS like the sample's gives
fast-converging gaits at every TL; the physical default is tested on the bundled sample PS in
test_sweep.py.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from coretray_cli.config.biped import load_biped
from coretray_cli.gait.problem import GaitProblem, Timing
from coretray_cli.gait.ps import load_ps
from coretray_cli.gait.solver import GaitSolver
from coretray_cli.gait.sweep import sweep
from gait_checks import check_gait

REPO = Path(__file__).resolve().parents[2]
EQ5 = {"single_swing": False, "objective": "regularised", "pelvis": "level", "timing": Timing("free", 0.0)}


@pytest.fixture(scope="module")
def cfg():
    return load_biped(REPO / "configs/biped/paper.yaml").model_copy(update={"step_time": (0.2, 4.0)})


@pytest.fixture(scope="module")
def problem(cfg, ps_file):
    return GaitProblem(cfg, load_ps(ps_file), **EQ5)


@pytest.fixture(scope="module")
def solver(problem):
    return GaitSolver(problem)          # the default mesh


@pytest.fixture(scope="module")
def answers(solver):
    return sweep(solver, [0.01, 0.1, 0.2, 0.3, 0.45], start=0.3, elastic=False).solutions


def test_feasible_valid_gaits_across_the_paper_range(problem, answers):
    assert [s.TL for s in answers] == [0.01, 0.1, 0.2, 0.3, 0.45]
    for sol in answers:
        assert sol.feasible, (sol.TL, sol.solver_status)
        assert sol.max_constraint_violation < 1e-6
        check_gait(problem, sol)
    by_tl = {s.TL: s for s in answers}
    assert by_tl[0.3].warm_from is None and by_tl[0.45].warm_from == 0.3 and by_tl[0.01].warm_from == 0.1


def test_local_defect_small_and_fourth_order(problem, answers):
    assert max(s.local_defect for s in answers) < 1e-3          # default mesh, every TL
    defects = []
    for n in (32, 64):                     # 16 intervals is not yet in the asymptotic range
        gs = GaitSolver(problem, n)
        sol = gs.solve(0.3, checks=False)
        assert sol.feasible
        defects.append(gs.tr.local_defect(sol.w))
    order = np.log2(defects[0] / defects[1])
    assert 3.5 < order < 5.5, (defects, order)


def test_local_defect_detects_a_wrong_node(solver, answers):
    sol = next(s for s in answers if s.TL == 0.3)
    tr = solver.cache.on_mesh(sol.nodes)
    w = sol.w.copy()
    w[20 * tr.n_var + 2] += 0.01                # qd_st at node 10
    assert tr.local_defect(w) > 5e-3
    assert tr.local_defect(sol.w) == pytest.approx(sol.local_defect, rel=1e-9)


def test_warm_start_reuses_the_neighbour(solver, answers):
    base = next(s for s in answers if s.TL == 0.3)
    cold = solver.solve(0.31, checks=False)
    warm = solver.solve(0.31, base, checks=False)
    assert warm.feasible and cold.feasible
    assert warm.iterations < cold.iterations / 2
    # a local optimum as good as the cold one (the NLP is not convex: they need not coincide)
    assert warm.objective == pytest.approx(cold.objective, rel=0.05)


def test_cold_solve_is_reproducible(solver):
    a = solver.solve(0.2, checks=False)
    b = solver.solve(0.2, checks=False)
    assert a.iterations == b.iterations and np.array_equal(a.w, b.w)


def test_objectives(cfg, ps_file):
    ps = load_ps(ps_file)
    for kw in ({"valid_strikes": False}, {"objective": "effort"}, {"objective": "feasibility"},
               {"objective": "fastest"}):
        prob = GaitProblem(cfg, ps, **{**EQ5, **kw})
        sol = GaitSolver(prob, 20).solve(0.3, checks=False)
        assert sol.feasible, (kw, sol.solver_status)
    # effort is lower under the effort objective than under the regulariser
    e = {}
    for obj in ("effort", "regularised"):
        prob = GaitProblem(cfg, ps, **{**EQ5, "objective": obj})
        sol = GaitSolver(prob, 20).solve(0.3, checks=False)
        w = np.r_[np.diff(sol.time), 0] + np.r_[0, np.diff(sol.time)]
        e[obj] = float(np.sum(0.5 * w * (sol.u ** 2).sum(1)))
    assert e["effort"] < e["regularised"]


def test_unreachable_step_is_reported_infeasible(cfg, ps_file):
    """Within the legs' reach but not within the rates and the friction cone: the solver says so."""
    prob = GaitProblem(cfg, load_ps(ps_file), **EQ5)
    sol = GaitSolver(prob, 10).solve(1.8, checks=False)
    assert not sol.feasible
    assert sol.solver_status not in ("Solve_Succeeded",)
    assert sol.max_constraint_violation > 1e-6
