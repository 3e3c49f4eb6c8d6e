"""Compiled integration paths: the tilt table, generated C against casadi's virtual machine,
the on-disk cache and the fallback without a compiler."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coretray_cli.cache import BoundedCache
from coretray_cli.config.tray import TrayConfig
from coretray_cli.tray import codegen, onestep
from coretray_cli.tray.dynamics import tray_dynamics
from coretray_cli.tray.simulate import _accel_and_torque, simulate_tray
from coretray_cli.tray.tilt import SmoothTilt, TiltSpline
from tray_data import base_tray

CFG = TrayConfig.model_validate(base_tray())
HAS_CC = codegen.compiler() is not None


def pumping_tilt(duration=20.0, rate=200.0, seed=3):
    """Quantised hall tilt at twice the swing frequency: drives the ball into both ends."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, 1.0 / rate)
    omega = tray_dynamics(CFG).small_oscillation_omega(-0.1)
    phi = -0.1 + 0.1 * np.sin(2.0 * omega * t)
    step = CFG.hall.rad_per_count
    phi = np.rint((phi + rng.normal(0.0, 0.3 * step, t.size)) / step) * step
    return t, SmoothTilt(t, phi)


def fresh_state(monkeypatch, tmp_path):
    """Empty in-process caches and a private on-disk cache."""
    monkeypatch.setenv("CORETRAY_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(codegen, "_LIBRARIES", BoundedCache(64))
    monkeypatch.setattr(codegen, "_LOADED", {})
    monkeypatch.setattr(codegen, "_FUNCTIONS", BoundedCache(64))


def test_poly_table_reproduces_the_spline_and_its_derivatives():
    t, tilt = pumping_tilt(duration=6.0)
    table = tilt.table
    assert table is not None and table.n > 50
    s = np.linspace(-0.5, 6.5, 20001)  # clamped outside the record
    phi, phid, phidd = table.evaluate(s)
    sc = np.clip(s, tilt.t_start, tilt.t_end)
    for got, want in ((phi, tilt.spline(sc)), (phid, tilt._d1(sc)), (phidd, tilt._d2(sc))):
        assert np.max(np.abs(got - want)) <= 1e-12 * np.max(np.abs(want))
    # scalar and 2-D times keep their shape
    assert np.shape(table.evaluate(1.0)[0]) == ()
    assert table.evaluate(s[:12].reshape(3, 4))[2].shape == (3, 4)
    # an interpolated profile has non-uniform breakpoints: no table, scipy path
    prof = TiltSpline.from_profile(tilt, 0.0, 1.0)
    assert prof.table is None


@pytest.mark.slow
@pytest.mark.skipif(not HAS_CC, reason="no C compiler")
def test_generated_code_matches_the_virtual_machine_with_bounces(monkeypatch, tmp_path):
    fresh_state(monkeypatch, tmp_path)
    t, tilt = pumping_tilt()
    assert t.size > 2 * onestep.CHUNK  # full runs and an overlapping last run
    kw = dict(theta0=0.1, rtol=1e-10, atol=1e-10, derived=True)
    fast = simulate_tray(CFG, tilt, t, **kw)
    assert fast.stats["compiled_rhs"] and fast.stats["method"] == "erk"
    assert len(list(tmp_path.glob("tray_events_*.so"))) == 1
    monkeypatch.setenv("CORETRAY_COMPILE", "0")
    slow = simulate_tray(CFG, tilt, t, **kw)
    assert not slow.stats["compiled_rhs"]
    assert len(fast.events) >= 4
    assert [(e.kind, e.end) for e in fast.events] == [(e.kind, e.end) for e in slow.events]
    ev_f = np.array([e.time for e in fast.events])
    ev_s = np.array([e.time for e in slow.events])
    assert np.max(np.abs(ev_f - ev_s)) < 1e-8
    # both within the tolerance of one another, away from the bounces' velocity jumps
    assert np.max(np.abs(fast.theta - slow.theta)) < 1e-8
    clear = np.all(np.abs(t[:, None] - ev_s[None, :]) > 0.01, axis=1)
    assert np.max(np.abs(fast.theta_dot - slow.theta_dot)[clear]) < 1e-7
    # compiled derived outputs: the same functions
    np.testing.assert_allclose(fast.tilt_torque, slow.tilt_torque, rtol=0, atol=1e-7)
    np.testing.assert_allclose(fast.ball_position, slow.ball_position, rtol=0, atol=1e-8)


@pytest.mark.slow
@pytest.mark.skipif(not HAS_CC, reason="no C compiler")
def test_generated_integrator_conserves_energy(monkeypatch, tmp_path):
    fresh_state(monkeypatch, tmp_path)
    t = np.arange(0.0, 10.0 + 1e-9, 0.005)
    tilt = SmoothTilt(t, np.full(t.size, -0.12))
    res = simulate_tray(CFG, tilt, t, theta0=1.0, thetadot0=0.5, c=0.0, rtol=1e-12,
                        atol=1e-12)
    assert res.stats["compiled_rhs"] and res.stats["integrator_calls"] >= 2
    dyn = tray_dynamics(CFG)
    E = dyn.energy_num(res.theta, res.theta_dot, res.phi, res.phi_dot)
    bottom = dyn.energy_num(0.0, 0.0, -0.12, 0.0)[0]
    assert np.max(np.abs(E - E[0])) / abs(E[0] - bottom) < 1e-8


def test_falls_back_to_the_virtual_machine_without_a_compiler(monkeypatch, tmp_path):
    fresh_state(monkeypatch, tmp_path)
    t, tilt = pumping_tilt(duration=12.0)   # bounces at both ends from 9.5 s on
    monkeypatch.setattr(codegen, "compiler", lambda: None)
    vm = simulate_tray(CFG, tilt, t, theta0=0.1, rtol=1e-10, atol=1e-10)
    assert not vm.stats["compiled_rhs"] and not list(tmp_path.iterdir())
    assert vm.stats["method"] == "erk" and len(vm.events) >= 2
    # the same answer as CVODES, which never compiles
    ref = simulate_tray(CFG, tilt, t, theta0=0.1, rtol=1e-10, atol=1e-10, method="bdf")
    assert [e.kind for e in vm.events] == [e.kind for e in ref.events]
    np.testing.assert_allclose(vm.theta, ref.theta, rtol=0, atol=1e-7)


@pytest.mark.slow
@pytest.mark.skipif(not HAS_CC, reason="no C compiler")
def test_compiled_libraries_are_reused_from_the_disk_cache(monkeypatch, tmp_path):
    fresh_state(monkeypatch, tmp_path)
    t, tilt = pumping_tilt(duration=6.0)
    first = simulate_tray(CFG, tilt, t, theta0=0.1, rtol=1e-10, atol=1e-10)
    assert first.stats["compiled_rhs"]
    libs = sorted(p.name for p in tmp_path.glob("*.so"))
    assert libs
    # a new process (empty in-process caches) loads the libraries without compiling
    fresh_state(monkeypatch, tmp_path)

    def no_compiling(*args, **kwargs):
        raise AssertionError("compiled although the library is cached")

    monkeypatch.setattr(codegen.subprocess, "run", no_compiling)
    tilt2 = SmoothTilt(tilt.samples_t, tilt.samples_phi)  # new tilt object: new integrators
    again = simulate_tray(CFG, tilt2, t, theta0=0.1, rtol=1e-10, atol=1e-10)
    assert again.stats["compiled_rhs"]
    assert sorted(p.name for p in tmp_path.glob("*.so")) == libs
    np.testing.assert_array_equal(again.theta, first.theta)
    monkeypatch.setenv("CORETRAY_COMPILE", "0")
    vm = simulate_tray(CFG, SmoothTilt(tilt.samples_t, tilt.samples_phi), t, theta0=0.1,
                       rtol=1e-10, atol=1e-10)
    assert not vm.stats["compiled_rhs"]
    np.testing.assert_allclose(first.theta, vm.theta, rtol=0, atol=1e-8)


def test_compiled_derived_outputs_equal_the_casadi_functions():
    dyn = tray_dynamics(CFG)
    rng = np.random.default_rng(1)
    n = 1300  # more than one batch, not a multiple
    th, thd = rng.uniform(-1.3, 1.3, n), rng.uniform(-3, 3, n)
    ph, phd, phdd = rng.uniform(-0.3, 0.3, n), rng.uniform(-1, 1, n), rng.uniform(-5, 5, n)
    resting = rng.uniform(size=n) < 0.1
    acc, tau = _accel_and_torque(dyn, th, thd, ph, phd, phdd, 0.01, resting)
    acc0, tau0 = dyn.accel_and_torque_num(th, thd, ph, phd, phdd, 0.01, resting)
    np.testing.assert_allclose(acc, acc0, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(tau, tau0, rtol=1e-12, atol=1e-12)
    assert np.all(acc[resting] == 0.0)
    assert math.isfinite(float(np.sum(tau)))


def test_cache_dir_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("CORETRAY_CACHE_DIR", str(tmp_path / "x"))
    assert codegen.cache_dir() == tmp_path / "x"
    monkeypatch.delenv("CORETRAY_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert codegen.cache_dir() == tmp_path / "coretray"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert codegen.cache_dir() == tmp_path / "home" / ".cache" / "coretray"
    for off in ("0", "off", "No", "false"):
        monkeypatch.setenv("CORETRAY_COMPILE", off)
        assert not codegen.compile_enabled()
    monkeypatch.setenv("CORETRAY_COMPILE", "1")
    assert codegen.compile_enabled()
