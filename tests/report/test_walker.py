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


# ---------------------------------------------------------------- the pelvis models (MODEL.md §3a)
def walker_model(pelvis, l_T=0.3):
    """The gait stage's own walker (casadi), an independent source of the points."""
    from coretray_cli.gait.model import TorsoParams, WalkerModel, WalkerParams
    torso = TorsoParams(1.0, l_T, 0.03) if pelvis == "torso" else None
    return WalkerModel(WalkerParams(M_t=1.089, m=0.544, r=0.9, a=0.45, pelvis=pelvis, torso=torso))


@pytest.mark.parametrize("pelvis", ["level", "bisecting", "torso"])
def test_points_equal_the_gait_models_points(pelvis):
    """Hip, swing foot, pelvis mass (and torso centre) equal gait/model.py's at random states, d_t != 0."""
    model = walker_model(pelvis)
    rng = np.random.default_rng(7)
    nq = 4 if pelvis == "torso" else 3
    q = rng.uniform(-0.6, 0.6, (20, nq))
    q[:, -1] = rng.uniform(0.1, 0.45, 20)                       # d_t well away from 0
    x = np.hstack([q, rng.normal(size=(20, nq))])               # rates are ignored
    p = points(x, 0.9, pelvis=pelvis, l_T=0.3)
    names = model.point_names
    for i in range(q.shape[0]):
        ref = np.asarray(model.points(q[i])).T                  # rows in point_names order
        for ours, theirs in (("hip", "hip"), ("swing", "swing_foot"), ("pelvis", "pelvis"), ("torso", "torso")):
            if theirs in names:
                np.testing.assert_allclose(p[ours][i], ref[names.index(theirs)], atol=1e-12)
    # the mass sits d_t along the unit rail direction from the hip
    np.testing.assert_allclose(np.linalg.norm(p["rail"], axis=1), 1.0)
    np.testing.assert_allclose(p["pelvis"] - p["hip"], q[:, -1:] * p["rail"], atol=1e-12)


def test_bisecting_and_torso_rails_point_where_model_md_says():
    q_st, q_sw, d = 0.3, -0.1, 0.25
    p = points(np.array([[q_st, q_sw, d]]), 1.0, pelvis="bisecting")
    b = 0.5 * (q_st + q_sw)                                      # half the inter-leg angle
    np.testing.assert_allclose(p["pelvis"][0] - p["hip"][0], d * np.array([np.cos(b), -np.sin(b)]), atol=1e-12)
    # level strike: the bisecting rail is level, the mass ahead of the hip at the same height
    qs = np.arcsin(0.15)
    p = points(np.array([[qs, -qs, d]]), 1.0, pelvis="bisecting")
    np.testing.assert_allclose(p["pelvis"][0], p["hip"][0] + [d, 0.0], atol=1e-12)
    # torso leaning forward by 0.2 rad: its centre ahead of and above the hip, the rail at right angles
    p = points(np.array([[0.1, -0.1, 0.2, d]]), 1.0, pelvis="torso", l_T=0.3)
    up = p["torso"][0] - p["hip"][0]
    np.testing.assert_allclose(up, 0.3 * np.array([np.sin(0.2), np.cos(0.2)]), atol=1e-12)
    assert up[0] > 0 and up[1] > 0.25
    assert abs(up @ p["rail"][0]) < 1e-12 and p["pelvis"][0, 1] < p["hip"][0, 1]   # the rail tips forward-down
    with pytest.raises(ValueError, match="l_T"):
        points(np.array([[0.1, -0.1, 0.2, d]]), 1.0, pelvis="torso")


def test_new_layout_is_read_with_its_pelvis_model_and_path(tmp_path):
    from report_factories import write_gait_run
    g = write_gait_run(tmp_path / "bisecting.h5", pelvis="bisecting", tls=(0.2, 0.3), s_0=0.3, T_c=2.0)
    gait = load_gait(g, 0.3)
    assert (gait.pelvis, gait.nq, gait.K, gait.externally_supported) == ("bisecting", 3, 1, False)
    assert gait.t_f == pytest.approx(2.0) and gait.number("s_0") == pytest.approx(0.3)
    assert gait.run["step_time"] == "cycle" and gait.run["phase"] == "free"
    # the stored d_des, shifted by the ball's phase s_0, not offset + PS(t / t_f) from the coefficients
    s = gait.time / gait.t_f
    np.testing.assert_allclose(gait.d_t_des, 0.2 + 0.05 * np.sin(2 * np.pi * (0.3 + s)), atol=1e-12)
    assert np.ptp(gait.d_t_des - gait.d_t) < 1e-12
    assert gait.support_moment is None
    level = load_gait(write_gait_run(tmp_path / "level.h5", pelvis="level", step_time="free"), 0.3)
    assert level.externally_supported and level.support_moment is not None
    assert level.support_moment.shape == level.time.shape


def test_torso_layout_and_its_refusals(tmp_path):
    from report_factories import write_gait_run
    g = write_gait_run(tmp_path / "torso.h5", pelvis="torso", tls=(0.3,), l_T=0.35)
    gait = load_gait(g, 0.3)
    assert gait.x.shape[1] == 8 and gait.u.shape[1] == 3 and gait.l_T == 0.35
    assert gait.input_names == ("u_st", "u_sw", "u2") and gait.coordinate_names[2] == "q_T"
    np.testing.assert_allclose(gait.d_t, gait.x[:, 3])
    with h5py.File(g, "a") as h5:                               # a level-sized state in a torso file
        x = h5["gaits/TL_0.300/x"][()]
        del h5["gaits/TL_0.300/x"]
        h5["gaits/TL_0.300/x"] = x[:, :6]
        h5["gaits/TL_0.300/x"].attrs["units"] = "rad"
    with pytest.raises(InputError, match=r"torso.h5: gaits/TL_0.300/x: expected shape \(33, 8\) for the torso"):
        load_gait(g, 0.3)
    g = write_gait_run(tmp_path / "torso2.h5", pelvis="torso", tls=(0.3,), l_T=0.35)
    with h5py.File(g, "a") as h5:
        h5.attrs["config"] = "name: paper\nr: 1.0\n"
    with pytest.raises(InputError, match="pelvis.torso.length"):
        load_gait(g, 0.3)
    with h5py.File(g, "a") as h5:
        h5.attrs["pelvis"] = "floating"
    with pytest.raises(InputError, match="torso2.h5: pelvis: unknown pelvis model 'floating'"):
        load_gait(g, 0.3)


def test_cycle_time_is_checked(tmp_path):
    from report_factories import write_gait_run
    g = write_gait_run(tmp_path / "stride.h5", K=2, tls=(0.3,))
    gait = load_gait(g, 0.3)                          # the strike between the steps appears twice
    assert gait.K == 2 and gait.t_f == pytest.approx(1.0) and gait.cycle_time == pytest.approx(2.0)
    assert np.sum(np.diff(gait.time) == 0) == 1
    with h5py.File(g, "a") as h5:
        t = h5["gaits/TL_0.300/time"][()]
        t[40] = t[10]                                 # step 1 runs back into step 0
        h5["gaits/TL_0.300/time"][...] = t
    with pytest.raises(InputError, match="stride.h5: gaits/TL_0.300/time: time must increase strictly"):
        load_gait(g, 0.3)
    g = write_gait_run(tmp_path / "steps.h5", K=2, tls=(0.3,))
    with h5py.File(g, "a") as h5:
        s = h5["gaits/TL_0.300/step"][()]
        h5["gaits/TL_0.300/step"][...] = s[::-1]
    with pytest.raises(InputError, match="steps.h5: gaits/TL_0.300/step: step indices must run 0, 1"):
        load_gait(g, 0.3)


def test_elastic_answer_is_drawn_when_no_tl_has_a_gait(tmp_path):
    from report_factories import write_gait_run
    from coretray_cli.report.walker import load_elastic_gait
    g = write_gait_run(tmp_path / "elastic.h5", K=2, tls=(0.3,), no_gait=(0.3,), deviation_needed=0.04)
    gait = load_gait(g, 0.3)
    assert gait.elastic and gait.group == "gaits/TL_0.300/elastic" and gait.valid
    assert gait.number("ps_tolerance") == pytest.approx(0.0404)
    dev = np.abs(gait.d_t - gait.d_t_des)
    assert 0.039 < dev.max() <= gait.number("ps_tolerance")
    assert load_elastic_gait(g, 0.31).group == "gaits/TL_0.300/elastic"
    mixed = write_gait_run(tmp_path / "mixed.h5", tls=(0.2, 0.3), no_gait=(0.3,))
    assert not load_gait(mixed, 0.3).elastic and load_gait(mixed, 0.3).tl == 0.2   # a real gait first
    assert load_elastic_gait(mixed, 0.2) is None
    bare = write_gait_run(tmp_path / "bare.h5", tls=(0.3,), no_gait=(0.3,), elastic_gait=False)
    with pytest.raises(NoSolutionError, match="no feasible gait and no elastic"):
        load_gait(bare, 0.3)


@pytest.mark.parametrize("pelvis", ["bisecting", "torso"])
def test_stride_walk_chains_both_steps_with_feet_on_the_ground(tmp_path, pelvis):
    from report_factories import write_gait_run
    gait = load_gait(write_gait_run(tmp_path / "stride.h5", pelvis=pelvis, K=2, tls=(0.3,)), 0.3)
    fps, n_steps = 20.0, 5
    w = walk(gait, n_steps=n_steps, fps=fps)
    np.testing.assert_allclose(w.stance_feet, [[0.3 * k, 0.0] for k in range(n_steps + 1)], atol=1e-12)
    assert w.cycle_step.tolist() == (w.step % 2).tolist()
    for j in range(n_steps):
        on = np.flatnonzero(w.step == j)
        stance = w.foot_a if j % 2 == 0 else w.foot_b
        swing = w.foot_b if j % 2 == 0 else w.foot_a
        np.testing.assert_allclose(stance[on], np.broadcast_to(w.stance_feet[j], (on.size, 2)), atol=1e-12)
        # post-strike: the new swing foot still stands where it was the stance foot (both on the ground)
        np.testing.assert_allclose(swing[on[0]], w.stance_feet[j - 1] if j else [-0.3, 0.0], atol=1e-12)
        # each frame shows step j % 2 of the stored cycle: the mass at d_t of that step, along its rail
        k = j % 2
        idx = gait.step_index(k)
        t_local = w.time[on] - w.time[on[0]]
        d = np.interp(t_local, gait.time[idx] - gait.time[idx[0]], gait.d_t[idx])
        np.testing.assert_allclose(w.pelvis[on] - w.hip[on], d[:, None] * w.rail[on], atol=1e-12)
        q_sw = np.interp(t_local, gait.time[idx] - gait.time[idx[0]], gait.x[idx, 1])
        np.testing.assert_allclose(swing[on] - w.hip[on], -np.stack([np.sin(q_sw), np.cos(q_sw)], 1),
                                   atol=1e-12)
    # the final frame is the last strike: the swing foot on the ground one step further on
    last_swing = w.foot_b if (n_steps - 1) % 2 == 0 else w.foot_a
    np.testing.assert_allclose(last_swing[-1], w.stance_feet[-1], atol=1e-12)
    if pelvis == "torso":
        np.testing.assert_allclose(np.linalg.norm(w.torso - w.hip, axis=1), 0.3)
        np.testing.assert_allclose(np.sum((w.torso - w.hip) * w.rail, axis=1), 0.0, atol=1e-12)
    else:
        assert w.torso is None
