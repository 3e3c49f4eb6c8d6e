"""fit-damping: c, theta0 and the release instant from a noisy release at constant tilt."""

import numpy as np
import pytest

from coretray_cli.errors import InputError
from coretray_cli.identify import damping
from coretray_cli.tray.simulate import simulate_tray

PHI = np.radians(-8.0)
FPS = 30.0


@pytest.fixture
def cfg(tray_cfg):
    return tray_cfg


def release(cfg, c, theta0, t0, duration, noise_deg=0.3, seed=0, fps=FPS, lost=0.03):
    """A measured release: at rest at theta0 until t0, then the simulated swing, plus noise."""
    t = np.arange(0.0, duration, 1.0 / fps)
    after = t > t0
    sim = simulate_tray(cfg, damping.ConstantTilt(PHI), np.concatenate([[t0], t[after]]),
                        theta0, 0.0, c)
    theta = np.full(t.size, theta0)
    theta[after] = np.asarray(sim.theta)[1:]
    rng = np.random.default_rng(seed)
    theta = theta + rng.normal(0.0, np.radians(noise_deg), t.size)
    theta[rng.uniform(size=t.size) < lost] = np.nan         # frames where the ball was not found
    phi = PHI + rng.integers(-1, 2, t.size) * cfg.hall.rad_per_count   # +-1 hall count
    return t, theta, phi


@pytest.mark.parametrize("c_true, theta0_deg, t0", [(0.012, 40.0, 0.43), (0.03, -25.0, 0.71)])
def test_known_c_is_recovered_within_3_percent(cfg, c_true, theta0_deg, t0):
    t, theta, phi = release(cfg, c_true, np.radians(theta0_deg), t0, duration=12.0)
    fit = damping.fit_damping(cfg, t, theta, phi)
    assert fit.c == pytest.approx(c_true, rel=0.03)
    assert fit.c_ci95[0] <= c_true <= fit.c_ci95[1]
    assert fit.theta0 == pytest.approx(np.radians(theta0_deg), abs=np.radians(0.2))
    assert fit.release_time == pytest.approx(t0, abs=0.02)
    # the residual is the measurement noise, nothing systematic left
    assert np.degrees(fit.residual_rms) == pytest.approx(0.3, rel=0.1)
    ok = np.isfinite(theta)
    assert np.all(np.isfinite(fit.theta_fitted)) and fit.n_used == ok.sum()


@pytest.mark.slow
def test_interval_matches_the_scatter_of_estimates(cfg):
    cs, stds = [], []
    for seed in range(6):
        t, theta, phi = release(cfg, 0.012, np.radians(35.0), 0.5, duration=8.0, noise_deg=1.0,
                                seed=seed + 10)
        fit = damping.fit_damping(cfg, t, theta, phi)
        cs.append(fit.c)
        stds.append(fit.c_std)
    spread = np.std(cs, ddof=1)
    # six samples: the sample std is within a factor 2 of the predicted one
    assert 0.5 < spread / np.mean(stds) < 2.0
    assert abs(np.mean(cs) - 0.012) < 3 * np.mean(stds)


def test_a_ball_that_never_moves_is_refused(cfg):
    t = np.arange(0.0, 8.0, 1 / FPS)
    rng = np.random.default_rng(1)
    theta = np.radians(30.0) + rng.normal(0.0, np.radians(0.3), t.size)
    with pytest.raises(InputError, match="never moves"):
        damping.fit_damping(cfg, t, theta, np.full(t.size, PHI))


def test_too_short_a_record_is_refused(cfg):
    t, theta, phi = release(cfg, 0.012, np.radians(40.0), 0.4, duration=2.5)
    with pytest.raises(InputError, match="too short"):
        damping.fit_damping(cfg, t, theta, phi)


def test_too_noisy_to_see_the_damping_is_refused(cfg):
    # barely one swing of a lightly damped ball in 5 deg of noise: c is not identified
    t, theta, phi = release(cfg, 0.002, np.radians(40.0), 0.3, duration=3.6, noise_deg=5.0)
    with pytest.raises(InputError, match="does not identify c"):
        damping.fit_damping(cfg, t, theta, phi)


def test_a_varying_or_level_tilt_is_refused(cfg):
    t, theta, phi = release(cfg, 0.012, np.radians(40.0), 0.4, duration=8.0)
    with pytest.raises(InputError, match="tilt varies"):
        damping.fit_damping(cfg, t, theta, phi + np.radians(1.0) * np.sin(t))
    with pytest.raises(InputError, match="no stable rest"):
        damping.fit_damping(cfg, t, theta, np.zeros(t.size))


@pytest.mark.slow
def test_correlated_tracking_errors_widen_the_interval(cfg):
    rng = np.random.default_rng(8)
    e = np.zeros(100000)
    for i in range(1, e.size):
        e[i] = 0.8 * e[i - 1] + rng.normal()
    assert damping.lag1_autocorrelation(e) == pytest.approx(0.8, abs=0.01)
    # a release seen through AR(1) errors (rho = 0.9, 0.3 deg stationary std)
    t, theta, phi = release(cfg, 0.012, np.radians(40.0), 0.43, duration=12.0, noise_deg=0.0, lost=0)
    e = np.zeros(t.size)
    for i in range(1, t.size):
        e[i] = 0.9 * e[i - 1] + np.sqrt(1 - 0.81) * rng.normal(0, np.radians(0.3))
    fit = damping.fit_damping(cfg, t, theta + e, phi)
    assert fit.residual_lag1 > 0.8
    widen = (fit.c_ci95_ar1[1] - fit.c_ci95_ar1[0]) / (fit.c_ci95[1] - fit.c_ci95[0])
    rho = fit.residual_lag1
    assert widen == pytest.approx(np.sqrt((1 + rho) / (1 - rho)), rel=1e-9)
    assert fit.c_ci95_ar1[0] <= 0.012 <= fit.c_ci95_ar1[1]
