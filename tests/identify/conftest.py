"""Shared fixtures of the identification tests: the paper's hardware tray."""

import numpy as np
import pytest

from coretray_cli.config.base import parse_config
from coretray_cli.config.tray import TrayConfig
from tray_data import base_tray

#: The hardware tray of the paper's Fig. 2 (docs/model.md reference values).
HARDWARE_TRAY = base_tray(name="hardware")


@pytest.fixture(scope="session")
def tray_cfg():
    """The hardware tray as a validated TrayConfig."""
    return parse_config(HARDWARE_TRAY, TrayConfig)


class PumpedTilt:
    """phi = phi0 + A sin(W t) (rad): pumps the ball near parametric resonance."""

    def __init__(self, phi0, amp, omega):
        self.phi0, self.amp, self.omega = phi0, amp, omega

    def phi(self, t):
        return self.phi0 + self.amp * np.sin(self.omega * np.asarray(t))

    def phi_dot(self, t):
        return self.amp * self.omega * np.cos(self.omega * np.asarray(t))

    def phi_ddot(self, t):
        return -self.amp * self.omega ** 2 * np.sin(self.omega * np.asarray(t))


@pytest.fixture(scope="session")
def pumped_run(tray_cfg):
    """30 s of the hardware tray pumped at twice its swing frequency, output at 300 Hz.

    phi = -8 deg + 3 deg sin(2 omega t), omega the small-oscillation frequency of
    docs/model.md; released from 0.8 rad with c = 0.02 N m s/rad, the swing first
    shrinks, then grows to about 60 deg without reaching the ends.
    """
    from coretray_cli.tray.simulate import simulate_tray

    cfg = tray_cfg
    phi0 = np.radians(-8.0)
    RB, K = cfg.ball.radius, cfg.ball.K
    sec2 = 1 / np.cos(np.radians(30.0)) ** 2
    omega = np.sqrt(cfg.gravity * abs(np.sin(phi0)) / (cfg.tray.R * (1 + K ** 2 * sec2 / RB ** 2)))
    t = np.arange(0.0, 30.0, 1 / 300)
    return simulate_tray(cfg, PumpedTilt(phi0, np.radians(3.0), 2 * omega), t, 0.8, 0.0, 0.02)
