import numpy as np
import pytest

from coretray_cli.config.tray import load_tray
from coretray_cli.errors import InputError
from coretray_cli.tray.initial import estimate_initial_state, polynomial_initial_state
from coretray_cli.tray.simulate import simulate_tray
from coretray_cli.tray.tilt import SmoothTilt


def test_polynomial_guess_skips_frames_not_found():
    t = np.arange(0, 1, 1 / 30)
    theta = 0.3 * np.sin(2.0 * t)
    found = np.ones(t.size, bool)
    found[:3] = False
    theta[5] = np.nan
    s = polynomial_initial_state(t, theta, found)
    assert s.t0 == t[3]
    assert s.theta0 == pytest.approx(0.3 * np.sin(2.0 * t[3]), abs=1e-4)
    assert s.thetadot0 == pytest.approx(0.6 * np.cos(2.0 * t[3]), abs=3e-3)


def test_refuses_too_few_frames():
    with pytest.raises(InputError, match="fewer than 5 found frames"):
        polynomial_initial_state([0, 0.1, 0.2], [0.0, 0.1, 0.2], source="t.h5")
    with pytest.raises(InputError, match="no frame"):
        polynomial_initial_state([0, 0.1], [np.nan, np.nan])


def test_model_fit_recovers_the_state_of_a_pumped_ball(repo):
    """A ball already moving fast when the video starts: rate to a few mrad/s."""
    cfg = load_tray(repo / "configs/trays/hardware.yaml")
    th = np.arange(0.0, 4.0, 1 / 200)
    phi = np.radians(-12 - 7 * np.cos(2 * np.pi * 0.87 * th))
    tilt = SmoothTilt(th, phi)
    frames = 0.4 + np.arange(0, 3.0, 1 / 30)
    truth = simulate_tray(cfg, tilt, frames, np.radians(-50.0), 2.5, derived=False).theta
    rng = np.random.default_rng(3)
    rate_err, rate_err_poly = [], []
    for _ in range(5):
        meas = truth + rng.normal(0, np.radians(0.1), truth.size)
        s = estimate_initial_state(cfg, tilt, frames, meas)
        assert s.theta0 == pytest.approx(np.radians(-50.0), abs=np.radians(0.05))
        rate_err.append(s.thetadot0 - 2.5)
        assert s.residual_rms < np.radians(0.15)
        rate_err_poly.append(polynomial_initial_state(frames, meas).thetadot0 - 2.5)
    rms, rms_poly = (np.sqrt(np.mean(np.square(e))) for e in (rate_err, rate_err_poly))
    assert rms < 0.01                 # rad/s
    assert rms < 0.5 * rms_poly       # the model beats differentiating the track
