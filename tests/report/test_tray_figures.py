"""Figs. 3b-3d: the simulated-vs-measured RMS against a hand computation, and the PNGs."""

import numpy as np
import pytest

from coretray_cli.errors import InputError
from coretray_cli.report import tray_figures
from coretray_cli.report.style import save_figure
from coretray_cli.report.tray_figures import compare_theta, make_fig3b, make_fig3cd

from report_factories import assert_png, write_sim, write_track


def test_rms_is_over_found_frames_inside_the_simulation(sim_track):
    sim, track, expected_deg, n_used = sim_track
    cmp_ = compare_theta(sim, track)
    assert cmp_.time.size == n_used
    assert cmp_.rms_deg == pytest.approx(expected_deg, rel=1e-9)


def test_simulation_is_interpolated_linearly_to_the_frame_times(tmp_path):
    ts = np.arange(0.0, 5.0)                  # theta_sim = t^2 at integer seconds
    sim = write_sim(tmp_path / "sim.h5", ts, ts**2, 0 * ts)
    tm = np.array([0.5, 1.5, 2.5, 3.25])
    # linear interpolation of t^2 between the samples: 0.5, 2.5, 6.5, 9 + 0.25 * 7 = 10.75
    track = write_track(tmp_path / "track.h5", tm, np.array([0.5, 2.0, 6.5, 9.75]), 0 * tm)
    cmp_ = compare_theta(sim, track)
    np.testing.assert_allclose(cmp_.theta_simulated, [0.5, 2.5, 6.5, 10.75])
    assert cmp_.rms_rad == pytest.approx(np.sqrt((0.5**2 + 1.0**2) / 4))


def test_fig3c_draws_the_measured_and_simulated_theta_and_their_difference(sim_track, tmp_path,
                                                                           monkeypatch):
    sim, track, expected_deg, n_used = sim_track
    drawn = {}

    def keep(fig, path):
        drawn["fig"] = fig
        return save_figure(fig, path)

    monkeypatch.setattr(tray_figures, "save_figure", keep)
    path, rms = make_fig3cd(sim, track, tmp_path / "figs" / "fig3c.png")
    assert rms == pytest.approx(expected_deg, rel=1e-9)
    assert_png(path, (7.0, 4.8))
    ax, ax_r = drawn["fig"].axes[:2]
    measured, simulated = ax.get_lines()[:2]
    cmp_ = compare_theta(sim, track)
    # the curves are the data in degrees: the found frames, the whole simulation
    np.testing.assert_allclose(measured.get_xdata(), cmp_.time)
    np.testing.assert_allclose(measured.get_ydata(), np.rad2deg(cmp_.theta_measured))
    assert len(measured.get_xdata()) == n_used
    ts = np.linspace(0.0, 10.0, 101)
    np.testing.assert_allclose(simulated.get_ydata(), np.rad2deg(0.1 * ts + 0.02))
    residual = ax_r.get_lines()[0]
    np.testing.assert_allclose(residual.get_ydata(),
                               np.rad2deg(cmp_.theta_simulated - cmp_.theta_measured))
    assert f"RMS difference {expected_deg:.3f} deg" in simulated.get_label()
    assert f"{n_used} frames" in measured.get_label()


@pytest.mark.slow
def test_fig3b_one_curve_per_design(tmp_path):
    t = np.linspace(0, 8, 400)
    phi = np.deg2rad(6) * np.sin(4 * t)
    sims = [write_sim(tmp_path / f"{n}.h5", t, a * np.sin(w * t), phi, name=n)
            for n, a, w in (("constant_alpha", 0.6, 2.0), ("cos_alpha_1", 0.5, 2.3),
                            ("cos_alpha_2", 0.7, 1.8), ("large_radius", 0.4, 1.5))]
    assert_png(make_fig3b(sims, tmp_path / "fig3b.png"), (7.0, 5.0))
    # different tilts are drawn too (the legend says they differ)
    other = write_sim(tmp_path / "other.h5", t, 0.3 * np.sin(t), 2 * phi, name="other")
    assert_png(make_fig3b([sims[0], other], tmp_path / "fig3b_mixed.png"), (7.0, 5.0))


def test_wrong_stage_and_disjoint_times_are_refused(sim_track, tmp_path):
    sim, track, _, _ = sim_track
    with pytest.raises(InputError, match=r"track.h5: stage: .*'track' artifact; expected simulate-tray"):
        make_fig3b([track], tmp_path / "x.png")
    with pytest.raises(InputError, match="expected track"):
        compare_theta(sim, sim)
    late = write_track(tmp_path / "late.h5", np.array([20.0, 21.0]), np.zeros(2), np.zeros(2))
    with pytest.raises(InputError, match="no found frame lies inside"):
        compare_theta(sim, late)
    assert not (tmp_path / "x.png").exists()
