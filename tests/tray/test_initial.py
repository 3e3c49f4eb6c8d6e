import numpy as np
import pytest

from coretray_cli.errors import InputError
from coretray_cli.tray.initial import initial_state_from_track


def _swing(t):
    # a pendulum-like swing: theta = A sin(w t + p)
    return 1.2 * np.sin(2.1 * t + 0.4), 1.2 * 2.1 * np.cos(2.1 * t + 0.4)


def test_recovers_angle_and_rate_of_a_moving_ball_under_noise():
    rng = np.random.default_rng(0)
    t = 0.4 + np.arange(0, 3, 1 / 30)
    theta, _ = _swing(t)
    errors = []
    for _ in range(200):
        meas = theta + rng.normal(0, np.radians(0.1), t.size)
        s = initial_state_from_track(t, meas)
        th0, td0 = _swing(t[0])
        errors.append((s.theta0 - th0, s.thetadot0 - td0))
    err = np.array(errors)
    assert s.t0 == t[0] and s.samples == 13
    assert np.sqrt(np.mean(err[:, 0] ** 2)) < np.radians(0.1)   # better than one frame
    assert np.sqrt(np.mean(err[:, 1] ** 2)) < 0.03              # rad/s
    assert abs(err[:, 1].mean()) < 0.005                        # unbiased


def test_skips_frames_not_found():
    t = np.arange(0, 1, 1 / 30)
    theta, rate = _swing(t)
    found = np.ones(t.size, bool)
    found[:3] = False
    theta = theta.copy()
    theta[5] = np.nan
    s = initial_state_from_track(t, theta, found)
    assert s.t0 == t[3]
    assert s.theta0 == pytest.approx(theta[3], abs=1e-6)
    assert s.thetadot0 == pytest.approx(rate[3], abs=1e-3)


def test_refuses_too_few_frames():
    with pytest.raises(InputError, match="fewer than 5 found frames"):
        initial_state_from_track([0, 0.1, 0.2], [0.0, 0.1, 0.2], source="t.h5")
    with pytest.raises(InputError, match="no frame"):
        initial_state_from_track([0, 0.1], [np.nan, np.nan])
