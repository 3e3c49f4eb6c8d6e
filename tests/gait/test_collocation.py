"""The transcription's input representation: linear inputs do not chatter where quadratic ones do.

On the paper's re-timed variant (level pelvis, t_f free, fastest step) from its guess, TL = 0.3 m
falls into a step that holds the swing foot still for most of it (the swing-foot constraint
active): the arc where free midpoint inputs have a direction the dynamics cannot see.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from coretray_cli.config.biped import load_biped
from coretray_cli.gait.collocation import HermiteSimpson
from coretray_cli.gait.problem import GaitProblem, Timing
from coretray_cli.gait.ps import load_ps
from coretray_cli.gait.solver import GaitSolver

REPO = Path(__file__).resolve().parents[2]
SAMPLE_PS = REPO / "sample_runs/end_to_end/ps.h5"


def _solve(controls: str):
    prob = GaitProblem(load_biped(REPO / "configs/biped/paper.yaml"), load_ps(SAMPLE_PS), pelvis="level",
                       timing=Timing("free", 0.0))
    solver = GaitSolver(prob, 64, method=HermiteSimpson(64, controls=controls))
    return solver.solve_on(solver.tr, 0.3, "cold", solver.tr.initial_guess())


def _held_phase(sol):
    """u1 at nodes and midpoints over 5-70 % of the step (after lift-off, the swing foot held still)."""
    s = sol.time[::2] / sol.t_f
    k0, k1 = int(np.searchsorted(s, 0.05)), int(np.searchsorted(s, 0.7))
    nodes = sol.u[2 * k0:2 * k1 + 1:2, 0]
    mids = sol.u[2 * k0 + 1:2 * k1:2, 0]
    return nodes, mids


@pytest.fixture(scope="module")
def solutions():
    if not SAMPLE_PS.exists():
        pytest.fail("the bundled sample PS is missing; make sample-data regenerates it")
    return {c: _solve(c) for c in ("linear", "quadratic")}


def test_linear_inputs_are_smooth_on_the_held_arc(solutions):
    sol = solutions["linear"]
    assert sol.physically_valid and sol.local_defect < 1e-2
    nodes, mids = _held_phase(sol)
    np.testing.assert_allclose(mids, 0.5 * (nodes[:-1] + nodes[1:]), atol=1e-7)
    # no node-to-node zigzag either: second differences far below the input's size
    span = np.abs(sol.u[:, 0]).max()
    assert np.abs(np.diff(nodes, 2)).max() < 0.02 * span


def test_quadratic_inputs_chatter_against_the_nodes(solutions):
    """Free midpoints drift from the nodes along the active swing-foot constraint (collocation docstring)."""
    lin, quad = solutions["linear"], solutions["quadratic"]
    assert quad.feasible
    nodes, mids = _held_phase(quad)
    offset = np.abs(mids - 0.5 * (nodes[:-1] + nodes[1:]))
    span = np.abs(quad.u[:, 0]).max()
    assert np.median(offset) > 0.02 * span
    # the motion is the same step: the chatter has no effect on it
    assert quad.t_f == pytest.approx(lin.t_f, rel=0.05)


def test_controls_are_checked():
    with pytest.raises(ValueError, match="controls"):
        HermiteSimpson(16, controls="cubic")
