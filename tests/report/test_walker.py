"""Walker kinematics (docs/model.md, walker), gait selection by TL and the chained multi-step walk."""

import h5py
import numpy as np
import pytest

from coretray_cli.errors import InputError, NoSolutionError
from coretray_cli.report.walker import load_gait, points, walk

from report_factories import gait_states, write_gait, write_sim


def test_points_follow_model_kinematics():
    # end of a TL = 0.3 step on level ground: q_st = -q_sw = asin(TL / 2 r)
    r, tl = 0.9, 0.3
    q = np.arcsin(tl / (2 * r))
    p = points(np.array([[q, -q, 0.12], [0.0, 0.0, -0.05]]), r, stance_foot=(2.0, 0.0))
    np.testing.assert_allclose(p["swing"][0], [2.0 + tl, 0.0], atol=1e-12)  # TL ahead, on the ground
    np.testing.assert_allclose(p["hip"][1], [2.0, r])                        # upright: hip above foot
    np.testing.assert_allclose(p["pelvis"] - p["hip"], [[0.12, 0.0], [-0.05, 0.0]])
    for leg in ("stance", "swing"):
        np.testing.assert_allclose(np.linalg.norm(p["hip"] - p[leg], axis=1), r)
    # a positive angle puts the foot behind the hip
    assert p["hip"][0, 0] > 2.0 and p["swing"][0, 0] > p["hip"][0, 0]


def test_nearest_feasible_gait_is_chosen(tmp_path):
    g = write_gait(tmp_path / "gait.h5", tls=(0.1, 0.2, 0.3, 0.4), infeasible=(0.4,), r=0.8)
    assert load_gait(g, 0.21).tl == 0.2
    gait = load_gait(g, 0.42)                         # 0.4 is infeasible: nearest feasible
    assert gait.tl == 0.3 and gait.feasible and gait.r == 0.8
    assert gait.group == "gaits/TL_0.300" and gait.t_f == pytest.approx(0.6 + 0.5 * 0.3)
    assert not load_gait(g, 0.42, feasible_only=False).feasible
    assert (gait.biped, gait.a) == ("paper", 0.5)          # from the recorded biped config
    none = write_gait(tmp_path / "none.h5", tls=(0.1,), infeasible=(0.1,))
    with pytest.raises(NoSolutionError, match="no feasible gait"):
        load_gait(none, 0.1)


def test_bad_gait_artifacts_are_refused(tmp_path):
    sim = write_sim(tmp_path / "sim.h5", [0.0, 1.0], [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(InputError, match="sim.h5: stage: .*expected solve-gait"):
        load_gait(sim, 0.3)
    g = write_gait(tmp_path / "gait.h5", tls=(0.3,), infeasible=())
    with h5py.File(g, "a") as h5:
        del h5["gaits/TL_0.300/x"]
        h5["gaits/TL_0.300/x"] = np.zeros((41, 3))
        h5["gaits/TL_0.300/x"].attrs["units"] = "rad"
    with pytest.raises(InputError, match=r"gait.h5: gaits/TL_0.300/x: expected shape \(41, 6\)"):
        load_gait(g, 0.3)


def _gait(tmp_path, tl=0.3):
    return load_gait(write_gait(tmp_path / "gait.h5", tls=(tl,), infeasible=()), tl)


def test_walk_advances_one_step_length_per_step_and_swaps_legs(tmp_path):
    gait = _gait(tmp_path)
    fps, n_steps = 30.0, 3
    w = walk(gait, n_steps=n_steps, fps=fps)
    n_per = round(gait.t_f * fps)
    assert w.time.size == n_steps * n_per + 1
    np.testing.assert_allclose(w.stance_feet, [[k * 0.3, 0.0] for k in range(n_steps + 1)], atol=1e-12)
    for k in range(n_steps):
        on = w.step == k
        stance = w.foot_a if k % 2 == 0 else w.foot_b        # legs swap roles each step
        np.testing.assert_allclose(stance[on], np.broadcast_to(w.stance_feet[k], stance[on].shape),
                                   atol=1e-12)
    # the new swing foot starts where it stood as the stance foot, and the hip does not jump
    first1 = np.flatnonzero(w.step == 1)[0]
    np.testing.assert_allclose(w.foot_a[first1], w.stance_feet[0], atol=1e-12)
    end0 = points(gait.x[-1:, :3], gait.r)
    np.testing.assert_allclose(w.hip[first1], end0["hip"][0], atol=1e-12)
    # the final frame is the last strike: the swing foot lands one step further on
    last_swing = w.foot_b if (n_steps - 1) % 2 == 0 else w.foot_a
    np.testing.assert_allclose(last_swing[-1], w.stance_feet[-1], atol=1e-12)
    # the pelvis mass slides on its rail as d_t(t) prescribes
    t_local = w.time[w.step == 0]
    np.testing.assert_allclose((w.pelvis - w.hip)[w.step == 0, 0],
                               np.interp(t_local, gait.time, gait.x[:, 2]))
    assert np.ptp((w.pelvis - w.hip)[:, 0]) > 0.09


def test_gait_states_fixture_is_periodic():
    t, x, u, grf = gait_states(0.3)
    np.testing.assert_allclose(x[0, :2], x[-1, 1::-1], atol=1e-12)   # q_st+ = q_sw-, q_sw+ = q_st-
