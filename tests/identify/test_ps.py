"""PS extraction: polynomial fit against truth, periodic constraints, round-trip segmentation."""

import numpy as np
import pytest
from numpy.polynomial import polynomial as P
from scipy.linalg import null_space
from scipy.stats import chi2

from coretray_cli.errors import InputError
from coretray_cli.identify import ps


def _periodic_truth():
    """A periodic quintic of tray size: a = N b with N the constraint null space."""
    N = null_space(ps.periodicity_constraints())
    rng = np.random.default_rng(7)
    a = N @ rng.normal(size=4)
    a *= 0.18 / np.max(np.abs(P.polyval(np.linspace(0, 1, 201), a)))
    return a


@pytest.mark.parametrize("form", ["unconstrained", "periodic"])
def test_coefficients_come_back_within_their_covariance(form):
    rng = np.random.default_rng(1)
    a_true = _periodic_truth() if form == "periodic" else np.array([0.02, 1.1, -2.0, -3.5, 7.0, -2.6])
    s = np.sort(rng.uniform(0, 1, 150))
    sigma = 0.002                       # m, tracking noise
    clean = P.polyval(s, a_true)
    d2, errs, covs = [], [], []
    for _ in range(300):
        fit = ps.fit_polynomial(s, clean + rng.normal(0, sigma, s.size), form)
        e = fit.coefficients - a_true
        d2.append(e @ np.linalg.pinv(fit.covariance, rcond=1e-10) @ e)
        errs.append(e)
        covs.append(fit.covariance)
    k = 6 if form == "unconstrained" else 4
    d2 = np.asarray(d2)
    # Mahalanobis distance of the estimate is chi^2 with k degrees of freedom
    assert abs(d2.mean() - k) < 4 * np.sqrt(2 * k / d2.size)
    assert np.mean(d2 < chi2.ppf(0.95, k)) > 0.9
    # the predicted covariance matches the scatter of the estimates (300 samples: ~4 %)
    emp = np.cov(np.asarray(errs).T)
    pred = np.mean(covs, axis=0)
    np.testing.assert_allclose(np.sqrt(np.diag(emp)), np.sqrt(np.diag(pred)), rtol=0.12)
    assert np.all(np.abs(np.mean(errs, axis=0)) < 4 * np.sqrt(np.diag(pred) / len(errs)))


def test_noise_free_quintic_is_reproduced_exactly():
    s = np.linspace(0, 1, 40)
    a = np.array([0.01, 0.9, -1.5, -2.0, 4.0, -1.2])
    fit = ps.fit_polynomial(s, P.polyval(s, a), "unconstrained")
    np.testing.assert_allclose(fit.coefficients, a, atol=1e-10)
    assert fit.r_squared == pytest.approx(1.0, abs=1e-12)
    a = _periodic_truth()
    fit = ps.fit_polynomial(s, P.polyval(s, a), "periodic")
    np.testing.assert_allclose(fit.coefficients, a, atol=1e-10)


def test_periodic_form_meets_constraints_and_matches_kkt():
    rng = np.random.default_rng(3)
    s = np.linspace(0, 1, 120)
    x = 0.15 * np.sin(2 * np.pi * s) + 0.04 * s + rng.normal(0, 0.003, s.size)   # not periodic
    fit = ps.fit_polynomial(s, x, "periodic")
    assert abs(fit(1.0) - fit(0.0)) < 1e-12
    assert abs(fit.derivative(1.0) - fit.derivative(0.0)) < 1e-12
    free = ps.fit_polynomial(s, x, "unconstrained")
    assert abs(free(1.0) - free(0.0)) > 1e-3
    # independent solution of the equality-constrained least squares (KKT system)
    V = P.polyvander(s, 5)
    C = ps.periodicity_constraints()
    K = np.block([[2 * V.T @ V, C.T], [C, np.zeros((2, 2))]])
    sol = np.linalg.solve(K, np.concatenate([2 * V.T @ x, np.zeros(2)]))
    np.testing.assert_allclose(fit.coefficients, sol[:6], rtol=1e-8, atol=1e-10)
    assert fit.rms_residual >= free.rms_residual


def _swing(t, period=3.1, amp=0.19, phase=0.4):
    return amp * np.sin(2 * np.pi * t / period + phase)


def test_turning_points_of_noisy_swing_with_glitches():
    rng = np.random.default_rng(5)
    t = np.arange(0.0, 20.0, 1 / 30)
    x = _swing(t) + rng.normal(0, 0.003, t.size)
    x[[50, 200, 201, 333]] += np.array([0.2, -0.3, -0.3, 0.25])     # tracking glitches
    x[[120, 400]] = np.nan                                          # frames not found
    tps = ps.find_turning_points(t, x)
    truth = (np.pi / 2 - 0.4 + np.pi * np.arange(13)) * 3.1 / (2 * np.pi)
    assert len(tps) == truth.size
    np.testing.assert_allclose([p.time for p in tps], truth, atol=0.02)
    assert [p.kind for p in tps] == ["max", "min"] * 6 + ["max"]
    trips = ps.find_round_trips(tps)
    assert len(trips) == 6
    np.testing.assert_allclose([r.duration for r in trips], 3.1, atol=0.03)
    rear = ps.find_round_trips(tps, start="rear")
    assert rear[0].start_end == "rear" and rear[0].start_time == pytest.approx(truth[1], abs=0.02)


def test_a_reversal_short_of_the_end_is_not_a_round_trip():
    t = np.arange(0.0, 12.0, 0.01)
    x = np.cos(2 * np.pi * t / 2.0)      # turning points at t = 0 (data start), 1, 2, ...
    # between t = 3 and 5 the ball turns back halfway instead of reaching the front end
    mid = (t > 3) & (t < 5)
    x[mid] = -1 + 1.2 * np.sin(np.pi * (t[mid] - 3) / 2) ** 2
    tps = ps.find_turning_points(t, x)
    assert not tps[0].time == 0.0                        # the data start is not a turn
    short = [p for p in tps if not p.at_end]
    assert len(short) == 1 and short[0].time == pytest.approx(4.0, abs=0.01)
    trips = ps.find_round_trips(tps)
    starts = [r.start_time for r in trips]
    # no trip may span the short reversal at t = 4
    assert all(not (r.start_time < 4.0 < r.end_time) for r in trips)
    # the turn at t = 5 is asymmetric (the short swing is flatter), hence the looser bound
    np.testing.assert_allclose(starts, [1.0, 5.0, 7.0, 9.0], atol=0.03)


def test_extract_ps_fits_the_chosen_cycle():
    t = np.arange(0.0, 16.0, 1 / 30)
    x = _swing(t)
    res = ps.extract_ps(t, x, cycle=2, form="unconstrained")
    assert res.cycle_index == 2
    assert res.cycle_duration == pytest.approx(3.1, abs=0.005)
    assert res.s.min() >= 0 and res.s.max() <= 1
    assert res.fit.r_squared > 0.99
    assert res.fit.rms_residual < 0.01
    np.testing.assert_allclose(res.fit(res.s), _swing(res.time), atol=0.02)


def test_no_complete_round_trip_is_refused():
    t = np.arange(0.0, 2.0, 0.01)
    with pytest.raises(InputError, match="no complete round trip"):
        ps.extract_ps(t, _swing(t, period=3.0))       # one swing and a bit
    with pytest.raises(InputError, match="no complete round trip"):
        ps.extract_ps(t, np.full(t.size, 0.05))         # ball at rest
    t = np.arange(0.0, 16.0, 1 / 30)
    with pytest.raises(InputError, match="round trip 9 requested"):
        ps.extract_ps(t, _swing(t), cycle=9)



def test_round_trips_of_a_pumped_tray_run_match_its_turning_points(tray_cfg, pumped_run):
    cfg, sim = tray_cfg, pumped_run
    t = sim.time
    assert not sim.events
    w = np.asarray(sim.theta_dot)
    k = np.flatnonzero(np.sign(w[1:]) != np.sign(w[:-1]))
    truth = (t[k] - w[k] * (t[k + 1] - t[k]) / (w[k + 1] - w[k]))[1:]     # drop the release
    x_truth = cfg.tray.R * np.sin(np.asarray(sim.theta)[k[1:]])
    # the camera: 30 frames/s, 1 mm noise on x
    frames = t[::10]
    x = np.asarray(sim.ball_position)[::10, 0] + np.random.default_rng(4).normal(0, 1e-3, frames.size)
    res = ps.extract_ps(frames, x)
    found = np.array([p.time for p in res.turning_points])
    assert found.size == truth.size
    err = found - truth
    assert np.max(np.abs(err)) < 0.03 and np.sqrt(np.mean(err ** 2)) < 0.012   # < 1 frame
    # every round trip is three consecutive reversals, all near the run's largest swing
    xmax = np.max(np.abs(x_truth))
    idx = [int(np.argmin(np.abs(truth - rt.start_time))) for rt in res.round_trips]
    assert len(idx) >= 4
    for i, rt in zip(idx, res.round_trips):
        assert rt.start_time == pytest.approx(truth[i], abs=0.03)
        assert rt.end_time == pytest.approx(truth[i + 2], abs=0.03)
        assert np.all(np.abs(x_truth[i:i + 3]) > 0.75 * xmax)
        assert np.sign(x_truth[i]) == np.sign(x_truth[i + 2]) != np.sign(x_truth[i + 1])
    assert np.all(np.diff(idx) == 2)
    # the small swings while the pumping builds up are no round trips
    assert np.all(np.abs(x_truth[:idx[0]]) < 0.8 * xmax)
    assert res.fit.r_squared > 0.99
