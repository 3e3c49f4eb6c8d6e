"""The tilt motor seen from the tray: reflected inertia, limits, electrical power."""

from __future__ import annotations

import numpy as np
import pytest

from coretray_cli.coupled.motor import Motor

MOTOR = Motor(gear_ratio=264, rated_torque=0.014123, peak_torque=0.042369, no_load_speed=1340.4,
              torque_constant=0.01603, winding_resistance=4.63, rotor_inertia=2.3303e-7)


def test_seen_from_the_tray():
    m = MOTOR
    assert m.reflected_inertia == pytest.approx(264 ** 2 * 2.3303e-7)
    assert m.peak_tray_torque == pytest.approx(11.185, abs=1e-3)
    assert m.rated_tray_torque == pytest.approx(3.7285, abs=1e-3)
    assert m.max_tilt_rate == pytest.approx(5.0773, abs=1e-4)
    assert m.stall_tray_torque == pytest.approx(264 * 0.01603 ** 2 * 1340.4 / 4.63)


def test_electrical_power_is_voltage_times_current():
    rng = np.random.default_rng(0)
    tau, phidot = rng.uniform(-10, 10, 50), rng.uniform(-5, 5, 50)
    np.testing.assert_allclose(MOTOR.electrical_power(tau, phidot), MOTOR.voltage(tau, phidot) * MOTOR.current(tau),
                               rtol=1e-12, atol=1e-12)
    # holding a torque still costs the winding's heat only; braking hard returns power
    assert MOTOR.electrical_power(5.0, 0.0) == pytest.approx(4.63 * (5.0 / (264 * 0.01603)) ** 2)
    assert MOTOR.electrical_power(-1.0, 3.0) < 0


def test_envelope_is_the_torque_speed_line():
    m = MOTOR
    # at zero speed the voltage line allows the stall torque, the peak torque binds first
    g = m.envelope(m.peak_tray_torque, 0.0)
    assert g[0] == pytest.approx(0.0, abs=1e-12) and g[2] < 0
    # spinning forward at half the no-load speed, the line leaves half the stall torque
    half = 0.5 * m.max_tilt_rate
    g = m.envelope(0.5 * m.stall_tray_torque, half)
    assert g[2] == pytest.approx(0.0, abs=1e-12)
    # braking (torque against the motion) at that speed the voltage is within the supply
    assert max(m.envelope(-0.5 * m.stall_tray_torque, half)[2:]) < 0


def test_report_of_a_sinusoid():
    t = np.linspace(0.0, 2.0, 4001)
    w = 2 * np.pi
    tau, phidot = 3.0 * np.sin(w * t), 0.5 * np.sin(w * t + 0.3)
    r = MOTOR.report(t, tau, phidot)
    assert r["rms_torque"] == pytest.approx(3.0 / np.sqrt(2), rel=1e-5)
    assert r["peak_torque"] == pytest.approx(3.0, rel=1e-5) and r["peak_tilt_rate"] == pytest.approx(0.5, rel=1e-5)
    copper = 4.63 * (3.0 / (264 * 0.01603)) ** 2 / 2 * 2.0
    assert r["mechanical_work"] == pytest.approx(2.0 * 3.0 * 0.5 / 2 * np.cos(0.3), rel=1e-5)
    assert r["electrical_energy_signed"] == pytest.approx(r["mechanical_work"] + copper, rel=1e-5)
    assert r["electrical_energy_drawn"] > r["electrical_energy_signed"]
    assert r["within_limits"] and r["rms_torque_fraction"] == pytest.approx(3.0 / np.sqrt(2) / 3.7285, rel=1e-3)
    assert not MOTOR.report(t, 5 * tau, phidot)["within_limits"]
