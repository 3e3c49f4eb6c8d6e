"""Synth profiles: analytic tilt derivatives, validation, the shipped files."""

import numpy as np
import pytest

from coretray_cli.config.base import parse_config
from coretray_cli.config.tilt_profile import TiltProfile, load_tilt_profile
from coretray_cli.errors import InputError


def _profile(tilt, **extra):
    return parse_config({"theta0_deg": 10, "tilt": tilt, **extra}, TiltProfile)


@pytest.mark.parametrize("tilt", [
    {"kind": "sinusoid", "offset_deg": -8, "amplitude_deg": 4, "frequency": 0.9, "phase_deg": 30, "ramp": 1.5},
    {"kind": "steps", "phi_deg": [-5, -15, 2], "times": [1.0, 2.0], "transition": 0.4},
    {"kind": "constant", "phi_deg": -8},
])
def test_derivatives_match_finite_differences(tilt):
    p = _profile(tilt).tilt
    t = np.linspace(0.0, 4.0, 4001) + 3e-4     # off the transitions' ends, where phi''' jumps
    h = 1e-5
    num_d = (p.phi(t + h) - p.phi(t - h)) / (2 * h)
    num_dd = (p.phi_dot(t + h) - p.phi_dot(t - h)) / (2 * h)
    assert np.abs(num_d - p.phi_dot(t)).max() < 1e-7
    assert np.abs(num_dd - p.phi_ddot(t)).max() < 1e-5


def test_steps_reach_their_levels_and_sinusoid_ramps_in():
    s = _profile({"kind": "steps", "phi_deg": [-5, -15], "times": [1.0], "transition": 0.4}).tilt
    assert s.phi(np.array([0.79, 1.0, 1.21])) == pytest.approx(np.radians([-5, -10, -15]))
    w = _profile({"kind": "sinusoid", "offset_deg": -8, "amplitude_deg": 4, "frequency": 1.0,
                  "phase_deg": 90, "ramp": 2.0}).tilt
    assert w.phi(np.array([0.0, 3.0])) == pytest.approx(np.radians([-8, -4]))
    assert w.phi_dot(np.array([0.0]))[0] == 0.0


@pytest.mark.parametrize("data, field, reason", [
    ({"tilt": {"kind": "steps", "phi_deg": [1, 2], "times": [1, 2]}}, "tilt.steps", "one more level"),
    ({"tilt": {"kind": "steps", "phi_deg": [1, 2, 3], "times": [1.0, 1.1], "transition": 0.3}}, "tilt.steps", "overlap"),
    ({"tilt": {"kind": "sinusoid", "offset_deg": -40, "amplitude_deg": 10, "frequency": 1}}, "tilt.sinusoid", "45 deg"),
    ({"tilt": {"kind": "wobble"}}, "tilt", "wobble"),
    ({"video": {"fps": 30, "exposure": 0.05}}, "video", "frame period"),
    ({"release_time": 1.0, "thetadot0": 0.5}, "", "at rest"),
])
def test_bad_profiles(tmp_path, data, field, reason):
    full = {"theta0_deg": 10, "tilt": {"kind": "constant", "phi_deg": -8}, **data}
    with pytest.raises(InputError) as info:
        parse_config(full, TiltProfile, source="p.yaml")
    assert reason in info.value.message and field in info.value.message


@pytest.mark.parametrize("name", ["end_to_end", "reversing", "release"])
def test_shipped_profiles_load(repo, name):
    p = load_tilt_profile(repo / f"configs/tilt/{name}.yaml")
    assert p.kind == name and 12 <= p.video.duration <= 20
    assert p.n_frames == round(p.video.duration * p.video.fps)
