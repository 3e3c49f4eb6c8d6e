"""Tilt input: hall conversion, log reading and its errors, the smoothing spline."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coretray_cli.config.tray import load_tray
from coretray_cli.errors import InputError
from coretray_cli.io.artifacts import Dataset, write_artifact
from coretray_cli.tray.tilt import (SmoothTilt, TiltSpline, counts_to_phi, phi_to_counts,
                                    read_tilt_log)


@pytest.fixture(scope="module")
def cfg():
    from pathlib import Path
    return load_tray(Path(__file__).resolve().parents[2] / "configs/trays/hardware.yaml")


def test_counts_phi_conversion(cfg):
    # 24 counts x 264 = one tray revolution
    assert counts_to_phi(6336, cfg.hall) == pytest.approx(2 * math.pi, rel=1e-15)
    assert counts_to_phi(-1, cfg.hall) == pytest.approx(-2 * math.pi / 6336, rel=1e-15)
    phi = np.array([-0.2, 0.0, 0.0123, 0.3])
    counts = phi_to_counts(phi, cfg.hall)
    assert counts.dtype == np.int64
    assert np.all(np.abs(counts_to_phi(counts, cfg.hall) - phi) <= 0.5 * cfg.hall.rad_per_count)
    np.testing.assert_allclose(counts_to_phi(phi_to_counts(phi, cfg.hall, quantize=False),
                                             cfg.hall), phi, rtol=1e-15)


def _quantised_sinusoid(cfg, seed=0, duration=20.0, rate=200.0):
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, 1.0 / rate)
    w, amp, off = 2 * math.pi * 0.7, 0.14, -0.05
    noisy = off + amp * np.sin(w * t + 0.4) + rng.normal(0.0, 0.5 * cfg.hall.rad_per_count, t.size)
    meas = counts_to_phi(phi_to_counts(noisy, cfg.hall), cfg.hall)
    truth = {"phi": lambda s: off + amp * np.sin(w * s + 0.4),
             "phi_dot": lambda s: amp * w * np.cos(w * s + 0.4),
             "phi_ddot": lambda s: -amp * w * w * np.sin(w * s + 0.4)}
    return t, meas, truth


def _rel_rms(a, b):
    return math.sqrt(np.mean((a - b) ** 2) / np.mean(b ** 2))


def test_smoothing_recovers_derivatives_of_quantised_noisy_sinusoid(cfg):
    t, meas, truth = _quantised_sinusoid(cfg)
    tilt = SmoothTilt(t, meas)
    s = np.linspace(t[0], t[-1], 8001)  # whole record, ends included
    assert _rel_rms(tilt.phi_ddot(s), truth["phi_ddot"](s)) < 0.05
    assert _rel_rms(tilt.phi_dot(s), truth["phi_dot"](s)) < 0.01
    # the smoothed phi is closer to the truth than the raw hall staircase
    assert np.sqrt(np.mean((tilt.phi(t) - truth["phi"](t)) ** 2)) < \
        0.5 * np.sqrt(np.mean((meas - truth["phi"](t)) ** 2))
    # a raw finite-difference phiddot would be useless: that is why we smooth
    fd = np.gradient(np.gradient(meas, t), t)
    assert _rel_rms(fd, truth["phi_ddot"](t)) > 1.0


def test_constant_tilt_is_reproduced_without_bias(cfg):
    t = np.sort(np.random.default_rng(3).uniform(0, 10, 2000))
    for value in (0.0, -0.1396263, counts_to_phi(7, cfg.hall)):
        tilt = SmoothTilt(t, np.full(t.size, value))
        s = np.linspace(0, 10, 1001)
        assert np.max(np.abs(tilt.phi(s) - value)) < 1e-13
        assert np.max(np.abs(tilt.phi_dot(s))) < 1e-11
        assert np.max(np.abs(tilt.phi_ddot(s))) < 1e-9


def test_mean_of_symmetric_noise_is_unbiased(cfg):
    # a constant tilt dithering between two counts: the smoothed mean equals the data mean
    rng = np.random.default_rng(4)
    t = np.arange(0, 10, 0.005)
    q = cfg.hall.rad_per_count
    meas = q * rng.integers(0, 2, t.size)
    tilt = SmoothTilt(t, meas)
    assert abs(np.mean(tilt.phi(t)) - np.mean(meas)) < 1e-3 * q


def test_casadi_functions_equal_numpy(cfg):
    t, meas, _ = _quantised_sinusoid(cfg, duration=5.0)
    tilt = SmoothTilt(t, meas)
    s = np.linspace(0.01, 4.98, 37)
    for f, g in zip(tilt.casadi_functions(), (tilt.phi, tilt.phi_dot, tilt.phi_ddot)):
        np.testing.assert_allclose(np.asarray(f(s[None, :])).ravel(), g(s), rtol=1e-12,
                                   atol=1e-12)


def test_profile_spline_interpolates_analytic_tilt():
    class Profile:
        def phi(self, t):
            return 0.1 * np.sin(3.0 * np.asarray(t))

        def phi_dot(self, t):
            return 0.3 * np.cos(3.0 * np.asarray(t))

        def phi_ddot(self, t):
            return -0.9 * np.sin(3.0 * np.asarray(t))

    sp = TiltSpline.from_profile(Profile(), 0.0, 10.0)
    s = np.linspace(0.0, 10.0, 3001)
    assert np.max(np.abs(sp.phi_ddot(s) - Profile().phi_ddot(s))) < 1e-7


@pytest.mark.parametrize("bad, match", [
    (dict(t=[0, 1], phi=[0, 0]), "at least 3"),
    (dict(t=[0, 1, 1], phi=[0, 0, 0]), "strictly increasing"),
    (dict(t=[0, 1, 2], phi=[0, np.nan, 0]), "finite"),
])
def test_smooth_tilt_rejects_bad_samples(bad, match):
    with pytest.raises(ValueError, match=match):
        SmoothTilt(bad["t"], bad["phi"])


def test_read_counts_and_phi_csv(tmp_path, cfg):
    p = tmp_path / "hall.csv"
    p.write_text("# hall log\nt,counts\n0.0,0\n0.005,3\n0.010,-2\n")
    log = read_tilt_log(p, cfg)
    np.testing.assert_allclose(log.t, [0, 0.005, 0.01])
    np.testing.assert_allclose(log.phi, np.array([0, 3, -2]) * 2 * math.pi / 6336)
    q = tmp_path / "phi.csv"
    q.write_text("phi,t\n0.1,0\n0.2,1\n0.3,2\n")
    log = read_tilt_log(q, cfg)
    np.testing.assert_allclose(log.phi, [0.1, 0.2, 0.3])
    assert log.first_theta is None


def test_read_track_artifact(tmp_path, cfg):
    p = tmp_path / "track.h5"
    t = np.linspace(0, 1, 11)
    theta = np.where(t < 0.25, np.nan, 0.5 - t)
    write_artifact(p, "track", {"time": Dataset(t, "s"), "phi": Dataset(0.01 * t, "rad"),
                                "theta": Dataset(theta, "rad"),
                                "found": Dataset(np.isfinite(theta), "1")})
    log = read_tilt_log(p, cfg)
    np.testing.assert_allclose(log.phi, 0.01 * t)
    assert log.first_theta == pytest.approx(0.5 - 0.3)
    wrong = tmp_path / "sim.h5"
    write_artifact(wrong, "simulate-tray", {"time": Dataset(t, "s")})
    with pytest.raises(InputError, match="expected track"):
        read_tilt_log(wrong, cfg)


@pytest.mark.parametrize("text, field, words", [
    ("time,counts\n0,1\n1,2\n2,3\n", "t", "column is missing"),
    ("t,angle\n0,1\n1,2\n2,3\n", "counts|phi", "column is missing"),
    ("t,phi\n0,0.1\n1,nan\n2,0.3\n", "phi", "NaN"),
    ("t,phi\n0,0.1\n1,0.2\n1,0.3\n", "t", "not strictly increasing at sample 2"),
    ("t,phi\n0,0.1\n2,0.2\n1,0.3\n", "t", "not strictly increasing"),
    ("t,phi\n0,0.1\n1,0.2\n", "t", "at least 3"),
    ("t,phi\n0,0.1\n1,abc\n2,0.3\n", "phi", "not a number"),
    ("t,phi\n0,0.1\n1\n2,0.3\n", "phi", "not a number"),
    ("", None, "empty"),
])
def test_bad_csv_logs_are_refused(tmp_path, cfg, text, field, words):
    p = tmp_path / "log.csv"
    p.write_text(text)
    with pytest.raises(InputError) as err:
        read_tilt_log(p, cfg)
    assert err.value.file == str(p)
    assert err.value.field == field
    assert words in err.value.reason


def test_unreadable_logs_are_refused(tmp_path, cfg):
    with pytest.raises(InputError, match="file not found"):
        read_tilt_log(tmp_path / "nope.csv", cfg)
    binary = tmp_path / "bin.csv"
    binary.write_bytes(b"\xff\xfe\x00\x81garbage")
    with pytest.raises(InputError, match="cannot read"):
        read_tilt_log(binary, cfg)
    with pytest.raises(InputError, match="not a file"):
        read_tilt_log(tmp_path, cfg)


@pytest.mark.parametrize("freq, tol", [(0.35, 1e-5), (0.7, 1e-5), (1.5, 1e-4), (3.0, 1e-3),
                                       (6.0, 3e-3)])
def test_smoothing_is_the_documented_zero_phase_low_pass(freq, tol):
    fc = 3.0
    t = np.arange(0.0, 40.0, 0.005)
    y = np.sin(2 * math.pi * freq * t)
    tilt = SmoothTilt(t, y, cutoff_hz=fc)
    inner = (t > 10) & (t < 30)
    gain_in_phase = np.sum(tilt.phi(t[inner]) * y[inner]) / np.sum(y[inner] ** 2)
    quad = np.cos(2 * math.pi * freq * t[inner])
    gain_quadrature = np.sum(tilt.phi(t[inner]) * quad) / np.sum(quad ** 2)
    assert gain_in_phase == pytest.approx(1.0 / (1.0 + (freq / fc) ** 6), abs=tol)
    assert abs(gain_quadrature) < 1e-6  # zero phase


def test_linear_and_quadratic_trends_are_unbiased():
    t = np.linspace(0.0, 5.0, 1001)
    y = 0.02 - 0.03 * t + 0.004 * t ** 2
    tilt = SmoothTilt(t, y)
    np.testing.assert_allclose(tilt.phi(t), y, atol=1e-12)
    np.testing.assert_allclose(tilt.phi_dot(t), -0.03 + 0.008 * t, atol=1e-10)
    np.testing.assert_allclose(tilt.phi_ddot(t), 0.008, atol=1e-8)


def test_combined_casadi_tilt_is_exact(cfg):
    t, meas, _ = _quantised_sinusoid(cfg, duration=6.0)
    for tilt in (SmoothTilt(t, meas), TiltSpline.from_profile(SmoothTilt(t, meas), 0.0, 5.9)):
        s = np.linspace(tilt.t_start, tilt.t_end, 997)
        out = np.asarray(tilt.casadi_tilt()(s[None, :]))
        np.testing.assert_allclose(out[0], tilt.phi(s), rtol=0, atol=1e-14)
        np.testing.assert_allclose(out[1], tilt.phi_dot(s), rtol=0, atol=1e-13)
        np.testing.assert_allclose(out[2], tilt.phi_ddot(s), rtol=0, atol=1e-12)


def test_evaluate_returns_the_three_derivatives(cfg):
    t, meas, _ = _quantised_sinusoid(cfg, duration=4.0)
    tilt = SmoothTilt(t, meas)
    s = np.linspace(-1.0, 5.0, 301)   # also outside the record: clamped like phi()
    phi, phid, phidd = tilt.evaluate(s)
    np.testing.assert_allclose(phi, tilt.phi(s), atol=1e-14)
    np.testing.assert_allclose(phid, tilt.phi_dot(s), atol=1e-13)
    np.testing.assert_allclose(phidd, tilt.phi_ddot(s), atol=1e-12)
