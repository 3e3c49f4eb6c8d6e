"""An independent re-check of a returned gait against the gait problem and the strike conditions.

Everything is recomputed from the walker model and the PS, not from the NLP: the path d_t
follows, the explicit equations of motion at the samples, step length and ground contact,
periodicity through the impact map over the cycle, contact forces and bounds, the strike.
"""

from __future__ import annotations

import numpy as np
import pytest


def check_gait(problem, sol, *, dyn_tol: float = 1e-6):
    """Re-check a returned gait (a :class:`GaitSolution` of ``problem``) independently of the NLP."""
    mdl, cfg = problem.model, problem.cfg
    nq, r = mdl.nq, mdl.rail_index
    x, u, grf = sol.x, sol.u, sol.grf
    K = int(sol.step.max()) + 1
    assert K == problem.K
    for k in range(K):
        i = sol.step_samples(k)
        s = (sol.time[i] - k * sol.t_f) / sol.t_f
        sigma = (sol.s_0 if problem.ps is not None and problem.timing.phase_free else
                 (0.0 if problem.ps is None else float(problem.timing.phase))) + (k + s) / K
        if problem.ps is not None:
            ps = problem.ps
            # the path's phase runs on; where it wraps, the smooth periodic path through PS
            path = (lambda v, n=0: ps.periodic(v, n)) if problem.wraps else ps
            d_path = sol.offset + path(sigma)
            np.testing.assert_allclose(sol.d_des[i], d_path, atol=1e-9)
            assert np.abs(d_path - sol.offset - ps(sigma % 1.0 if problem.wraps else sigma)).max() < 1e-4
            if problem.exact:
                np.testing.assert_allclose(x[i, r], d_path, atol=1e-9)
                np.testing.assert_allclose(x[i, nq + r], path(sigma, 1) / (K * sol.t_f), atol=1e-9)
            else:
                tol = problem.ps_tolerance
                assert np.abs(x[i, r] - d_path).max() <= tol + 1e-7
        # the explicit equations of motion at the samples
        for j in i[::9]:
            xd = np.asarray(mdl.xdot(x[j], u[j])).ravel()
            np.testing.assert_allclose(xd[nq:], sol.qdd[j], atol=dyn_tol * (1 + np.abs(xd[nq:]).max()))
            np.testing.assert_allclose(np.asarray(mdl.grf(x[j], u[j])).ravel(), grf[j], atol=1e-5)
        # step length and swing foot on the ground at the end of the step
        end = i[-1]
        foot = np.asarray(mdl.swing_foot(x[end, :nq])).ravel()
        assert foot @ mdl.tangent == pytest.approx(sol.TL, abs=1e-7)
        assert foot @ mdl.normal == pytest.approx(0.0, abs=1e-7)
        # periodic through the impact map: the next step starts where the strike leaves the walker
        x_plus, impulse, v_sw, v_trail = (np.asarray(v).ravel() for v in
                                          mdl.impact(problem.impact_variant)(x[end]))
        nxt = sol.step_samples((k + 1) % K)[0]
        np.testing.assert_allclose(x[nxt], x_plus, atol=1e-6)
        # the strike: swing foot descending, pushing impulse inside the cone, trailing foot lifting off
        if problem.valid_strikes:
            assert v_sw[1] < 0 and impulse[1] >= -1e-9 and abs(impulse[0]) <= cfg.mu * impulse[1] + 1e-8
            assert v_trail[1] > 0
    # contact along the step: F_N > 0 inside the friction cone
    assert grf[:, 1].min() >= cfg.min_normal_force - 1e-7
    assert np.all(np.abs(grf[:, 0]) <= cfg.mu * grf[:, 1] + 1e-7)
    # bounds of the config
    b = cfg.bounds
    assert np.abs(x[:, :2]).max() <= np.radians(b.q_deg[1]) + 1e-7
    assert np.abs(x[:, nq:nq + 2]).max() <= b.qdot[1] + 1e-7
    assert np.abs(u[:, -1]).max() <= b.u2[1] + 1e-7
    if problem.valid_strikes:
        assert sol.strikes_valid
