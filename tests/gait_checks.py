"""An independent re-check of a returned gait against eq. (5) and the strike conditions."""

from __future__ import annotations

import numpy as np
import pytest


def check_gait(problem, sol):
    """Re-check a returned gait against eq. (5) and the strike conditions, independently of the NLP."""
    mdl, cfg = problem.model, problem.cfg
    x, u, grf, t = sol.x, sol.u, sol.grf, sol.time
    # d_t follows mount_offset + PS(t / t_f) exactly, and its rate too
    s = t / sol.t_f
    np.testing.assert_allclose(x[:, 2], cfg.mount_offset + problem.ps(s), atol=1e-12)
    np.testing.assert_allclose(x[:, 5], problem.ps(s, 1) / sol.t_f, atol=1e-12)
    # step length and swing foot on the ground at t_f
    foot = np.asarray(mdl.swing_foot(x[-1, :3])).ravel()
    assert foot @ mdl.tangent == pytest.approx(sol.TL, abs=1e-7)
    assert foot @ mdl.normal == pytest.approx(0.0, abs=1e-7)
    # periodic through the impact map
    x_plus = np.asarray(mdl.impact(problem.impact_variant)(x[-1])[0]).ravel()
    np.testing.assert_allclose(x[0], x_plus, atol=1e-6)
    # contact: F_N > 0 inside the friction cone; inputs within Table II; ground force is Newton's
    assert grf[:, 1].min() >= cfg.min_normal_force - 1e-7
    assert np.all(np.abs(grf[:, 0]) <= cfg.mu * grf[:, 1] + 1e-7)
    assert np.abs(u).max() <= 100 + 1e-7 and np.abs(x[:, :2]).max() <= np.pi / 2 + 1e-7
    assert np.abs(x[:, 3:5]).max() <= 5 + 1e-7
    for i in range(0, len(t), 7):
        np.testing.assert_allclose(np.asarray(mdl.grf(x[i], u[i])).ravel(), grf[i], atol=1e-6)
    # strike: recompute from the model
    _, impulse, v_sw, v_trail = (np.asarray(v).ravel() for v in mdl.impact(problem.impact_variant)(x[-1]))
    # (to within Ipopt's constraint tolerance, 1e-8: the friction cone can be active at the strike)
    assert v_sw[1] < 0 and impulse[1] >= 0 and abs(impulse[0]) <= cfg.mu * impulse[1] + 1e-8
    assert v_trail[1] > 0
    assert sol.strike.valid
