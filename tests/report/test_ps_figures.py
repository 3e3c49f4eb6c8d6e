"""Figs. 4a/4b: round trips (recorded by fit-ps or detected), the selected one, the PS curve."""

import numpy as np
import pytest

from coretray_cli.errors import InputError
from coretray_cli.identify.ps import run_fit_ps
from coretray_cli.io.artifacts import write_artifact
from coretray_cli.report.ps_figures import (detect_round_trips, make_fig4a, make_fig4b, ps_eval,
                                            round_trips, sagittal_x)

from report_factories import assert_png, write_ps, write_sim, write_track

T = 4.0   # s, period of the ball's round trip in these runs


def _sim(tmp_path, t_end=21.0):
    """theta = 1.2 cos(2 pi t / T): x = R sin(theta) has maxima at t = kT, minima at (k + 1/2) T."""
    t = np.linspace(0.0, t_end, 2101)
    return write_sim(tmp_path / "e2e.h5", t, 1.2 * np.cos(2 * np.pi * t / T),
                     0.05 * np.sin(4 * np.pi * t / T))


@pytest.mark.slow
def test_round_trips_recorded_by_fit_ps_are_used(tmp_path):
    sim = _sim(tmp_path)
    res = run_fit_ps(sim, cycle=2)
    ps = write_artifact(tmp_path / "ps.h5", "fit-ps", res, inputs=[sim], command="coretray fit-ps")
    trips = round_trips(ps, sim)
    assert trips.origin == "recorded by fit-ps"
    assert len(trips.spans) == len(res.round_trips) >= 4
    for (a, b), rt in zip(trips.spans, res.round_trips):
        assert (a, b) == pytest.approx((rt.start_time, rt.end_time))
        assert b - a == pytest.approx(T, abs=0.02)           # one period per round trip
    assert trips.selected == 2
    assert trips.selected_span == pytest.approx((res.cycle.start_time, res.cycle.end_time))
    assert_png(make_fig4a(ps, sim, tmp_path / "fig4a.png"), (7.0, 3.8))
    assert_png(make_fig4b(ps, tmp_path / "fig4b.png"), (6.0, 3.8))


def test_detected_round_trips_run_between_like_turning_points():
    t = np.linspace(0.0, 20.0, 4001)
    x = 0.18 * np.sin(2 * np.pi * t / T)                # maxima at T/4 + kT
    spans = detect_round_trips(t, x)
    assert len(spans) == 4
    for k, (a, b) in enumerate(spans):
        assert a == pytest.approx(T / 4 + k * T, abs=0.006)
        assert b - a == pytest.approx(T, abs=0.006)
    x[::7] = np.nan                                     # frames not found are bridged
    assert len(detect_round_trips(t, x)) == 4
    assert detect_round_trips(t, 0 * t) == []
    assert detect_round_trips(t[:1000], x[:1000]) == []    # less than one round trip


def test_without_a_recorded_list_the_fit_segmentation_is_redone(tmp_path):
    sim = _sim(tmp_path)
    res = run_fit_ps(sim, cycle=1)
    data = {k: v for k, v in res.datasets().items() if not k.startswith("round_trips/")}
    ps = write_artifact(tmp_path / "ps.h5", "fit-ps", data, attrs=res.attrs(),
                        inputs=[sim], command="coretray fit-ps")
    trips = round_trips(ps, sim)
    assert trips.origin == "detected from x(t)" and trips.selected == 1
    np.testing.assert_allclose(trips.spans, [(r.start_time, r.end_time) for r in res.round_trips])
    assert_png(make_fig4a(ps, sim, tmp_path / "fig4a.png"), (7.0, 3.8))


def test_ps_polynomial_and_bad_fit_artifacts(tmp_path):
    np.testing.assert_allclose(ps_eval([1.0, -2.0, 0.5], [0.0, 1.0, 2.0]), [1.0, -0.5, -1.0])
    sim = _sim(tmp_path)
    with pytest.raises(InputError, match="e2e.h5: stage: .*expected fit-ps"):
        make_fig4b(sim, tmp_path / "x.png")
    ps = write_ps(tmp_path / "ps.h5", sim, [0.0, 1.0, -1.0, 0, 0, 0], 0.0, T)
    import h5py
    with h5py.File(ps, "a") as h5:
        del h5["x"]
        h5["x"] = np.zeros(3)
        h5["x"].attrs["units"] = "m"
    with pytest.raises(InputError, match="ps.h5: x: has 3 points but s has 60"):
        make_fig4b(ps, tmp_path / "x.png")
