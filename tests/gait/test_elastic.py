"""The elastic answer: a step length without a gait says how far the mass would have to leave the path.

A walker whose hip torque is limited to 0.02 N m cannot follow the sample-like PS at the ball's
own clock (its gaits need about 2 N m); the elastic problem finds the smallest deviation of d_t from
the path for which a gait exists, names the constraints in the way, and is checked by a re-solve
at 1.01 times that deviation.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from coretray_cli.config.biped import load_biped
from coretray_cli.gait.collocation import HermiteSimpson
from coretray_cli.gait.elastic import VERIFY_FACTOR, ElasticSolver, checked, map_solution
from coretray_cli.gait.problem import GaitProblem
from coretray_cli.gait.ps import load_ps
from coretray_cli.gait.refine import MeshRefinement
from gait_checks import check_gait

REPO = Path(__file__).resolve().parents[2]
HIP_LIMIT = 0.02            # N m


@pytest.fixture(scope="module")
def weak_hip():
    cfg = load_biped(REPO / "configs/biped/paper.yaml")
    return cfg.model_copy(update={"bounds": cfg.bounds.model_copy(update={"u1": (-HIP_LIMIT, HIP_LIMIT)})})


@pytest.fixture(scope="module")
def answer(weak_hip, ps_file):
    prob = GaitProblem(weak_hip, load_ps(ps_file))
    es = ElasticSolver(prob, HermiteSimpson(16), MeshRefinement())
    return prob, es, es.answer(0.3, None)


@pytest.mark.slow
def test_elastic_answer_is_found_verified_and_named(answer):
    prob, es, ans = answer
    assert ans.found and ans.verified, ans.notes
    assert 0.005 < ans.ps_deviation_needed < 0.1                  # m: centimetres, not the whole rail
    # the hip torque bound is what stands in the way
    assert any(a.startswith("u1 ") for a in ans.active), ans.active
    # the elastic answer keeps d_t within eps of the path, and eps is the largest deviation it uses
    el = ans.elastic
    dev = np.abs(el.x[:, prob.model.rail_index] - el.d_des)
    assert dev.max() <= ans.ps_deviation_needed + 1e-7
    assert dev.max() == pytest.approx(ans.ps_deviation_needed, rel=1e-3)


@pytest.mark.slow
def test_check_gait_at_the_tolerance_passes_every_check(answer):
    prob, es, ans = answer
    gait = ans.gait
    assert checked(gait, MeshRefinement())
    assert gait.eps == pytest.approx(VERIFY_FACTOR * ans.ps_deviation_needed)
    tol_problem = replace(es.check.problem, ps_tolerance=gait.eps)
    check_gait(tol_problem, gait)
    assert np.abs(gait.u[:, 0]).max() <= HIP_LIMIT + 1e-7


@pytest.mark.slow
def test_map_solution_carries_states_inputs_and_extras(answer):
    prob, es, ans = answer
    el = ans.elastic
    tr = es.check.cache.on_mesh(el.nodes)
    w = map_solution(el, es.elastic.problem, tr)
    X, U, A, tf, e = tr.unpack(w)
    np.testing.assert_allclose(X[0], el.x, atol=1e-7)
    np.testing.assert_allclose(U[0], el.u, atol=1e-7)       # clipped to the bounds Ipopt relaxes by 1e-8
    assert tf == el.t_f
    assert e[tr.problem.extra_index("s_0")] == pytest.approx(el.w[el.w.size - len(es.elastic.problem.extras)])


@pytest.mark.slow
def test_an_answer_of_no_deviation_is_solved_on_the_path(ps_file):
    """Where the gait problem has a gait, the elastic answer needs no deviation: the gait solved from
    it follows the path exactly, passes every check, and is returned without the 1.01 x check."""
    from coretray_cli.gait.solver import GaitSolver
    from coretray_cli.gait.sweep import EXACT_FROM_ELASTIC, exact_from_elastic

    prob = GaitProblem(load_biped(REPO / "configs/biped/paper.yaml"), load_ps(ps_file))
    method, refinement = HermiteSimpson(16), MeshRefinement()
    es = ElasticSolver(prob, method, refinement)
    solver = GaitSolver(prob, 16, method=method, refinement=refinement)
    calls = []

    def exact(el):
        calls.append(el.eps)
        return exact_from_elastic(solver, es, el, 0.3)

    ans = es.answer(0.3, None, exact)
    assert calls and calls[0] < EXACT_FROM_ELASTIC, calls
    assert ans.exact and ans.verified and ans.found
    assert checked(ans.gait, refinement)
    assert np.isnan(ans.gait.eps)                     # not the band's check: the path itself
    dev = np.abs(ans.gait.x[:, prob.model.rail_index] - ans.gait.d_des)
    assert dev.max() < 1e-6
    check_gait(prob, ans.gait)
    # a deviation beyond the threshold is not re-solved on the path
    far = replace(ans.elastic, eps=2 * EXACT_FROM_ELASTIC)
    assert exact_from_elastic(solver, es, far, 0.3) is None
