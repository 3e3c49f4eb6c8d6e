"""Defect-driven mesh refinement: the split rule, the interpolation, and a refined gait of the default problem."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from coretray_cli.config.biped import load_biped
from coretray_cli.gait.problem import GaitProblem
from coretray_cli.gait.ps import load_ps
from coretray_cli.gait.refine import MeshRefinement, refine_mesh
from coretray_cli.gait.solver import GaitSolver

ERROR_ORDER = 5

REPO = Path(__file__).resolve().parents[2]
SAMPLE_PS = REPO / "sample_runs/end_to_end/ps.h5"
#: below what the 16-interval starting mesh reaches at TL = 0.45 m
TOL = 1e-5
#: the starting mesh of these tests
START = 16


def test_refine_mesh_splits_where_the_defect_is():
    nodes = np.linspace(0.0, 1.0, 9)
    d = np.array([1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 2e-2, 1e-1, 2e-3])
    new = refine_mesh(nodes, d, 1e-3, max_intervals=64, multiple=16, safety=0.25)
    assert new[0] == 0.0 and new[-1] == 1.0 and np.all(np.diff(new) > 0)
    assert (new.size - 1) % 16 == 0 and new.size - 1 <= 64
    assert np.all(np.isin(nodes, new))                       # old nodes kept: each interval cut in pieces
    pieces = np.array([np.count_nonzero((new > a) & (new <= b)) for a, b in zip(nodes[:-1], nodes[1:])])
    assert np.all(d / pieces ** ERROR_ORDER <= 0.25e-3)         # every predicted defect below safety * tol
    assert pieces[6] >= pieces[5] >= pieces[7] > 1               # the worst interval is cut finest
    # pieces are equal within an old interval
    k = 6
    inner = new[(new >= nodes[k]) & (new <= nodes[k + 1])]
    np.testing.assert_allclose(np.diff(inner), (nodes[k + 1] - nodes[k]) / pieces[k])
    # nothing above the tolerance: the mesh stays; the cap holds
    np.testing.assert_array_equal(refine_mesh(nodes, np.full(8, 1e-5), 1e-3), nodes)
    capped = refine_mesh(nodes, np.full(8, 1.0), 1e-3, max_intervals=20, multiple=4)
    assert capped.size - 1 == 20


@pytest.fixture(scope="module")
def refined():
    """The default problem on the sample PS at TL = 0.45 m, from 16 intervals."""
    if not SAMPLE_PS.exists():
        pytest.fail("the bundled sample PS is missing; make sample-data regenerates it")
    prob = GaitProblem(load_biped(REPO / "configs/biped/paper.yaml"), load_ps(SAMPLE_PS))
    ref = MeshRefinement(tol=TOL, max_intervals=192, max_rounds=3, multiple=16)
    gs = GaitSolver(prob, START, refinement=ref)
    return prob, gs, gs.solve(0.45)


def test_interpolation_reproduces_the_transcription_interpolants(refined):
    prob, gs, sol = refined
    tr = gs.cache.on_mesh(sol.nodes)
    # onto the same mesh: nodes exactly, midpoints by the Hermite cubic = the collocated midpoints
    w = tr.interpolate(sol.w, tr)
    np.testing.assert_allclose(w, sol.w, atol=1e-6)
    # onto every interval halved: old nodes kept, new nodes are the old midpoints (states and inputs)
    halves = np.sort(np.r_[sol.nodes, 0.5 * (sol.nodes[:-1] + sol.nodes[1:])])
    fine = gs.cache.on_mesh(halves)
    Xf, Uf, Af, tf, e = fine.unpack(tr.interpolate(sol.w, fine))
    X, U, A, tf0, e0 = tr.unpack(sol.w)
    assert tf == tf0 and np.array_equal(e, e0)
    np.testing.assert_allclose(Xf[0, 0::4], X[0, 0::2], atol=1e-12)
    np.testing.assert_allclose(Xf[0, 2::4], X[0, 1::2], atol=1e-7)
    np.testing.assert_allclose(Uf[0, 2::4], U[0, 1::2], atol=1e-12)
    # the accelerations follow the explicit dynamics at the new points
    np.testing.assert_allclose(Af[0, 0::4], A[0, 0::2], atol=1e-6)


def test_refinement_meets_the_tolerance_and_the_defect_falls(refined):
    prob, gs, sol = refined
    assert sol.feasible and sol.physically_valid, sol.solver_status
    h = sol.defect_history
    assert sol.refinement_rounds >= 1 and len(h) == sol.refinement_rounds + 1
    assert h[0] > TOL                                             # the starting mesh is not enough
    assert all(b < a for a, b in zip(h, h[1:]))                   # each round improves it
    assert sol.local_defect == h[-1] < TOL
    # recomputed independently on the returned mesh (non-uniform: finer in the swing)
    tr = gs.cache.on_mesh(sol.nodes)
    assert tr.local_defect(sol.w) == pytest.approx(sol.local_defect, rel=1e-6)
    assert np.all(tr.interval_defects(sol.w) < TOL)
    ds = np.diff(sol.nodes)
    assert ds.max() / ds.min() >= 2 and sol.n_intervals <= 192
    assert sol.time[-1] == pytest.approx(sol.t_f) and sol.x.shape == (2 * sol.n_intervals + 1, 6)


def test_warm_start_from_the_neighbour_on_the_starting_mesh(refined):
    prob, gs, sol = refined
    assert sol.start is not None and sol.start.n_intervals == START and sol.start.local_defect == sol.defect_history[0]
    nxt = gs.solve(0.44, sol)
    assert nxt.feasible and nxt.warm_from == 0.45 and nxt.local_defect < TOL
    first = nxt.start or nxt
    assert first.n_intervals == START                                 # warm: on the starting mesh
    # and on down the sweep, each from the one before: most take a few iterations
    iters, prev = [first.iterations], nxt
    for tl in (0.43, 0.42, 0.41):
        prev = gs.solve(tl, prev)
        assert prev.feasible and prev.warm_from == pytest.approx(tl + 0.01)
        iters.append((prev.start or prev).iterations)
    cold = gs.solve(0.42, checks=False).iterations
    assert np.median(iters) < 30 and np.median(iters) < cold / 2, (iters, cold)
