"""Fig. 4c, Fig. 4d and the TL sweep from solve-gait artifacts: what is drawn, where."""

import h5py
import numpy as np
import pytest

from coretray_cli.errors import InputError
from coretray_cli.report.gait_figures import (fig4c_figure, fig4d_figure, frame_states, make_fig4c, make_fig4d,
                                              make_tl_sweep, run_label, sweep_table, tl_sweep_figure)
from coretray_cli.report.walker import load_gait

from report_factories import assert_png, write_gait, write_gait_run


def _lines(fig, gid):
    """Every line with ``gid`` in a figure, axes by axes: [(axes index, x data, y data)]."""
    return [(i, np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float))
            for i, ax in enumerate(fig.axes) for line in ax.lines if line.get_gid() == gid]


def _title(fig):
    return " ".join(fig.get_suptitle().split())          # as read, line breaks aside


@pytest.mark.slow
def test_gait_figures_are_written(tmp_path):
    g = write_gait(tmp_path / "gait.h5")                 # an artifact from before the pelvis models: level
    gait = load_gait(g, 0.3)
    assert_png(make_fig4c(gait, tmp_path / "fig4c.png"), (7.0, 7.7))   # + the support-moment panel
    frames = assert_png(make_fig4d(gait, tmp_path / "fig4d.png"))
    assert frames.shape[1] == 900                 # 7.5 in at 120 dpi; height follows the walker
    assert_png(make_tl_sweep(g, tmp_path / "sweep.png"))
    # piecewise-constant inputs (one per interval) are drawn as steps
    gait.u = gait.u[:-1]
    (_, t, u1), = _lines(fig4c_figure(gait), "u1")
    np.testing.assert_allclose(u1, gait.u[:, 0])
    np.testing.assert_allclose(t, gait.time[:-1] - gait.time[0])


def test_legacy_desired_pelvis_path_is_recomputed_from_the_coefficients(tmp_path):
    g = write_gait(tmp_path / "gait.h5", tls=(0.3,), infeasible=())
    coeffs = [0.05, 0.1, -0.1, 0.0, 0.0, 0.0]
    with h5py.File(g, "a") as h5:
        h5.attrs["ps_coefficients"] = coeffs
        h5.attrs["mount_offset"] = 0.2
    gait = load_gait(g, 0.3)
    assert gait.pelvis == "level" and gait.K == 1
    s = gait.time / gait.t_f
    np.testing.assert_allclose(gait.d_t_des, 0.2 + 0.05 + 0.1 * s - 0.1 * s**2)
    fig = fig4c_figure(gait)
    (_, t, y), = _lines(fig, "d_des")
    np.testing.assert_allclose(y, gait.d_t_des)
    assert "externally supported" in _title(fig) and "support moment not recorded" in \
        " ".join(t.get_text() for ax in fig.axes for t in ax.texts)


def test_fig4c_draws_the_stored_path_inputs_and_support_moment(tmp_path):
    gait = load_gait(write_gait_run(tmp_path / "level.h5", pelvis="level", step_time="free", T_c=2.0), 0.3)
    fig = fig4c_figure(gait)
    (_, t, y), = _lines(fig, "d_des")
    np.testing.assert_allclose(y, gait.d_t_des)                     # the stored path, s_0 shift and all
    np.testing.assert_allclose(t, gait.time - gait.time[0])
    (_, _, tau), = _lines(fig, "support_moment")
    np.testing.assert_allclose(tau, gait.support_moment)
    assert len(_lines(fig, "u1")) == len(_lines(fig, "u2")) == 1 and not _lines(fig, "q_T")
    title = _title(fig)
    for words in ("level pelvis, externally supported", "t_f = 0.700 s (free)", "time scale 2.86",
                  "s_0 = 0.300 (free)"):
        assert words in title, (words, title)
    torso = load_gait(write_gait_run(tmp_path / "torso.h5", pelvis="torso"), 0.3)
    fig = fig4c_figure(torso)
    assert all(len(_lines(fig, name)) == 1 for name in ("q_T", "u_st", "u_sw", "u2"))
    assert not _lines(fig, "support_moment") and "externally" not in _title(fig)
    assert "torso pelvis" in _title(fig) and "t_f = 2.000 s (one round trip of the ball)" in _title(fig)
    assert "time scale 1.00 (the ball's own clock)" in _title(fig)


def test_fig4c_of_a_stride_draws_each_step_apart(tmp_path):
    gait = load_gait(write_gait_run(tmp_path / "stride.h5", K=2, tls=(0.3,)), 0.3)
    fig = fig4c_figure(gait)
    pieces = _lines(fig, "q_st")
    assert len(pieces) == 2                       # no line across the strike (q_st jumps there)
    np.testing.assert_allclose(np.concatenate([p[2] for p in pieces]), gait.x[:, 0])
    assert "t_f = 1.000 s (half a round trip)" in _title(fig) and "2 steps per cycle" in _title(fig)
    assert fig.get_size_inches().tolist() == [7.0, 6.4]                 # no support panel


def _walker_points(pelvis, q, l_T=0.3):
    """Points from gait/model.py (independent of the report's kinematics), r = 1, stance foot at 0."""
    from coretray_cli.gait.model import TorsoParams, WalkerModel, WalkerParams
    torso = TorsoParams(1.0, l_T, 0.03) if pelvis == "torso" else None
    model = WalkerModel(WalkerParams(M_t=1.089, m=0.544, r=1.0, a=0.5, pelvis=pelvis, torso=torso))
    return [dict(zip(model.point_names, np.asarray(model.points(qi)).T)) for qi in q]


@pytest.mark.parametrize("pelvis,K", [("bisecting", 1), ("bisecting", 2), ("torso", 1), ("level", 2)])
def test_fig4d_draws_the_models_points_and_feet_on_the_ground_at_strikes(tmp_path, pelvis, K):
    gait = load_gait(write_gait_run(tmp_path / "g.h5", pelvis=pelvis, K=K, tls=(0.3,)), 0.3)
    fig = fig4d_figure(gait)
    frames = frame_states(gait, 8 if K == 1 else 4 * K)
    ref = _walker_points(pelvis, [x[:gait.nq] for _, _, x in frames])
    drawn = {gid: _lines(fig, gid) for gid in ("pelvis", "hip", "stance_leg", "swing_leg", "rail", "torso")}
    assert len(drawn["pelvis"]) == len(frames) == 8
    for i, ((k, tk, x), p) in enumerate(zip(frames, ref)):
        _, px, py = drawn["pelvis"][i]
        np.testing.assert_allclose([px[0], py[0]], p["pelvis"], atol=1e-12)   # the mass where the model puts it
        _, sx, sy = drawn["swing_leg"][i]
        np.testing.assert_allclose([sx[1], sy[1]], p["swing_foot"], atol=1e-12)
        _, lx, ly = drawn["stance_leg"][i]
        np.testing.assert_allclose([lx[0], ly[0]], [0.0, 0.0], atol=1e-12)
        _, rx, ry = drawn["rail"][i]                                         # the rail through mass and hip
        rail = np.array([rx[1] - rx[0], ry[1] - ry[0]])
        rel = p["pelvis"] - p["hip"]
        assert abs(rail[0] * rel[1] - rail[1] * rel[0]) < 1e-12
        if pelvis == "torso":
            _, tx, ty = drawn["torso"][i]
            np.testing.assert_allclose([tx[1], ty[1]], p["torso"], atol=1e-12)
            assert abs(rail @ (p["torso"] - p["hip"])) < 1e-12
            assert ty[1] > ty[0]                                             # upright: above the hip
        if np.isclose(tk, 0.0) or np.isclose(tk, gait.step_duration(k)):   # start and strike
            assert abs(sy[1]) < 1e-12 and abs(abs(sx[1]) - 0.3) < 1e-12
    strikes = [t for t in fig.axes if t.get_title().endswith("strike")]
    assert len(strikes) == K
    if pelvis == "level":
        assert "externally supported" in _title(fig)
    if (pelvis, K) == ("torso", 1):
        assert_png(make_fig4d(gait, tmp_path / "fig4d.png"))


def test_sweep_table_is_sorted_by_tl_and_keeps_flags(tmp_path):
    g = write_gait(tmp_path / "gait.h5", tls=(0.3, 0.1, 0.4, 0.2), infeasible=(0.4,))
    tab = sweep_table(g)
    np.testing.assert_allclose(tab["TL"], [0.1, 0.2, 0.3, 0.4])
    assert tab["feasible"].tolist() == [True, True, True, False]
    # the factory marks the first-written gait (TL = 0.3) as failing the strike checks
    assert tab["strikes_valid"].tolist() == [True, True, False, False]
    assert tab["valid"].tolist() == [True, True, False, False]        # derived for old artifacts
    np.testing.assert_allclose(tab["t_f"], 0.6 + 0.5 * tab["TL"])
    new = sweep_table(write_gait_run(tmp_path / "new.h5", tls=(0.3, 0.1, 0.2), no_gait=(0.1,)))
    np.testing.assert_allclose(new["ps_deviation_needed"], [0.04, np.nan, np.nan])
    assert new["valid"].tolist() == [False, True, True] and new["_run"]["pelvis"] == "bisecting"
    assert new["active_constraints"][0].startswith("q_sw upper bound")


def test_sweep_without_summary_is_refused(tmp_path):
    g = write_gait(tmp_path / "gait.h5")
    with h5py.File(g, "a") as h5:
        del h5["summary/min_FN"]
    with pytest.raises(InputError, match="gait.h5: summary/min_FN: required dataset is missing"):
        make_tl_sweep(g, tmp_path / "sweep.png")
    assert not (tmp_path / "sweep.png").exists()


def test_tl_sweep_draws_two_variants_and_the_needed_deviation(tmp_path):
    default = write_gait_run(tmp_path / "default.h5", tls=(0.1, 0.2, 0.3), no_gait=(0.1, 0.3),
                             deviation_needed=0.025)
    paper = write_gait_run(tmp_path / "paper.h5", pelvis="level", step_time="free", tls=(0.1, 0.2, 0.3))
    fig = tl_sweep_figure([default, paper])
    (_, tl, dev), = _lines(fig, "elastic_verified_0")
    np.testing.assert_allclose(tl, [0.1, 0.3])
    np.testing.assert_allclose(dev, [25.0, 25.0])                   # mm
    assert _lines(fig, "elastic_verified_1")[0][1].size == 0          # the paper's variant: a gait everywhere
    texts = [t.get_text() for leg in fig.legends + [lg for sf in fig.subfigs for lg in sf.legends]
             for t in leg.get_texts()]
    assert any(t.startswith("bisecting pelvis; t_f = T_c (the ball's round trip), s_0 free") for t in texts)
    assert any(t.startswith("level pelvis, externally supported; t_f free (re-timed)") for t in texts)
    ylabels = [ax.get_ylabel() for ax in fig.axes]
    assert any("support" in y for y in ylabels) and any("deviation" in y for y in ylabels)
    # without a level artifact there is no support-moment panel
    fig = tl_sweep_figure(default)
    assert not any("support" in ax.get_ylabel() for ax in fig.axes)
    # the deviation panel says why it is empty
    notes = lambda fig: " ".join(t.get_text() for ax in fig.axes for t in ax.texts)   # noqa: E731
    assert "every step length has a gait on the tray's path" in notes(tl_sweep_figure(paper))
    none = write_gait_run(tmp_path / "none.h5", tls=(0.2, 0.3), no_gait=(0.3,), deviation_needed=float("nan"),
                          elastic_gait=False)
    assert "no elastic answer found" in notes(tl_sweep_figure(none))
    assert run_label({"pelvis": "torso", "step_time": "cycle", "steps_per_cycle": 2, "phase": 0.25}) == \
        "torso pelvis; t_f = T_c / 2 (a stride per round trip), s_0 = 0.25"
    assert_png(make_tl_sweep([default, paper], tmp_path / "sweep.png"))


@pytest.mark.parametrize("infeasible", [(0.4,), ()])
def test_tl_sweep_panels_fill_the_figure(tmp_path, infeasible):
    """With or without infeasible step lengths the panels span the figure (a legend-only
    marker drawn on an axis transform once squeezed them into the corners)."""
    g = write_gait(tmp_path / "gait.h5", infeasible=infeasible)
    rgb = assert_png(make_tl_sweep(g, tmp_path / "sweep.png"))
    ink = (rgb < 245).any(axis=2)                                # lines, markers and the grid
    h, w = ink.shape
    for rows in (slice(int(0.15 * h), int(0.2 * h)), slice(int(0.4 * h), int(0.45 * h)),
                 slice(int(0.65 * h), int(0.7 * h))):
        for cols in (slice(int(0.2 * w), int(0.45 * w)), slice(int(0.65 * w), int(0.9 * w))):
            assert ink[rows, cols].any(), (rows, cols)           # each panel reaches into its place
