"""Synthetic experiments: the truth, the hall log, the manifest, the shipped profiles, and
the `synth` / `track` commands end to end."""

import math

import numpy as np
import pytest
import yaml

from coretray_cli.cli import main
from coretray_cli.config.run import load_run
from coretray_cli.config.base import parse_config
from coretray_cli.config.tilt_profile import TiltProfile, load_tilt_profile
from coretray_cli.errors import InputError
from coretray_cli.io.artifacts import read_artifact
from coretray_cli.tray.simulate import simulate_tray
from coretray_cli.tray.tilt import counts_to_phi, read_tilt_log
from coretray_cli.vision.camera import PinholeCamera
from coretray_cli.vision.synth import run_synth, simulate_profile


def _cli(*args) -> int:
    with pytest.raises(SystemExit) as info:
        main([str(a) for a in args])
    return info.value.code


def _profile(**changes) -> TiltProfile:
    data = {"name": "t", "theta0_deg": 30, "tilt": {"kind": "constant", "phi_deg": -8},
            "video": {"duration": 1.0, "time_offset": 0.2, "fps": 30, "noise": 2.0}}
    data.update(changes)
    return parse_config(data, TiltProfile)


def test_truth_hall_log_and_manifest(tmp_path, tray_cfg, kinect, geometry, repo_root):
    prof = _profile(tilt={"kind": "sinusoid", "offset_deg": -8, "amplitude_deg": 3, "frequency": 0.9})
    out = run_synth(tray_cfg, kinect, prof, tmp_path, camera_path=repo_root / "configs/camera/kinect_v1.yaml")
    tr = out.truth
    assert np.allclose(tr.time, 0.2 + np.arange(30) / 30)
    assert np.allclose(tr.ball_position, geometry.ball_center_world(tr.theta, tr.phi))
    assert np.allclose(tr.pixel, PinholeCamera(kinect).project(tr.ball_position))
    # hall log: 200 Hz, whole counts, within half a count of the true tilt, past the video's end
    log = read_tilt_log(out.hall, tray_cfg)
    assert np.allclose(np.diff(log.t), 1 / 200) and log.t[-1] >= tr.time[-1] + 0.4
    counts = np.loadtxt(out.hall, delimiter=",", skiprows=2)[:, 1]
    assert np.array_equal(counts, np.round(counts))
    step = 2 * np.pi / 6336
    assert np.abs(counts_to_phi(counts, tray_cfg.hall) - prof.tilt.phi(log.t)).max() <= step / 2 + 1e-12
    # theta is the simulator's for that tilt from the profile's start
    ref = simulate_tray(tray_cfg, prof.tilt, np.concatenate([[0.0], tr.time]), prof.theta0)
    assert np.abs(ref.theta[1:] - tr.theta).max() < 1e-6
    run = load_run(tmp_path / "run.yaml")
    assert run.manifest.time_offset == 0.2 and run.manifest.kind == "custom"
    for key in ("video", "hall", "tray", "camera"):
        assert run.file(key).is_file()


def test_release_holds_the_ball_until_the_release_instant(tray_cfg):
    prof = _profile(release_time=0.5)
    t = np.linspace(0.2, 1.2, 51)
    sim = simulate_profile(prof, tray_cfg, t)
    held = t < 0.5
    assert np.all(sim.theta[held] == prof.theta0) and np.all(sim.theta_dot[held] == 0)
    t_ref = np.unique(np.concatenate([[0.5], t[~held]]))
    ref = simulate_tray(tray_cfg, prof.tilt, t_ref, prof.theta0)
    assert np.abs(sim.theta[~held] - ref.theta[np.searchsorted(t_ref, t[~held])]).max() < 1e-9
    assert sim.theta[-1] < prof.theta0 - 0.1          # released towards theta = 0 at phi < 0


def test_profile_driving_the_ball_into_a_stop_is_refused(tmp_path, tray_cfg, kinect):
    prof = _profile(theta0_deg=60, tilt={"kind": "constant", "phi_deg": 10})   # ends are downhill
    with pytest.raises(InputError, match="stop") as info:
        run_synth(tray_cfg, kinect, prof, tmp_path, profile_path="p.yaml")
    assert info.value.field == "tilt"
    out = run_synth(tray_cfg, kinect, prof, tmp_path, allow_stops=True)
    assert out.impacts and out.impacts[0].end == "upper"


def _peaks(theta):
    """Turning points of theta (rad) as (index, value)."""
    d = np.diff(theta)
    idx = np.flatnonzero(np.sign(d[1:]) != np.sign(d[:-1])) + 1
    return theta[idx]


def test_shipped_profiles_do_what_they_say(tray_cfg, repo_root):
    lo, hi = tray_cfg.tray.theta_limits
    runs = {}
    for name in ("end_to_end", "reversing", "release"):
        prof = load_tilt_profile(repo_root / f"configs/tilt/{name}.yaml")
        t = np.arange(0.0, prof.end_time, 0.01)
        sim = simulate_profile(prof, tray_cfg, t)
        assert not sim.events, f"{name}: the ball touches an end"
        assert prof.kind == name
        runs[name] = (prof, t, sim)
    # end to end: several round trips, every swing past 55 deg on alternating sides, short of the ends
    prof, t, sim = runs["end_to_end"]
    video = t >= prof.video.time_offset
    pk = _peaks(sim.theta[video])
    assert len(pk) >= 8
    assert np.all(np.abs(pk) > math.radians(55)) and np.all(np.sign(pk[1:]) != np.sign(pk[:-1]))
    assert np.abs(sim.theta).max() < hi - math.radians(2)
    # the tilt pumps at about twice the swing frequency
    swing_hz = (len(pk) - 1) / 2 / (t[video][-1] - t[video][0])
    assert prof.tilt.frequency == pytest.approx(2 * swing_hz, rel=0.15)
    # reversing: starts near the lower end and always turns back before the upper half
    prof, t, sim = runs["reversing"]
    pk = _peaks(sim.theta)
    assert sim.theta[0] < lo / 2 and np.all(pk[pk > 0] < hi / 2) and (pk > 0).sum() >= 4
    # release: held, then a decaying oscillation about theta = 0
    prof, t, sim = runs["release"]
    assert np.all(sim.theta[t < prof.release_time] == prof.theta0)
    pk = np.abs(_peaks(sim.theta[t > prof.release_time]))
    assert len(pk) >= 8 and np.all(np.diff(pk) < 0)


def test_synth_then_track_commands(tmp_path, repo_root):
    prof = tmp_path / "p.yaml"
    prof.write_text(yaml.safe_dump({"name": "cli", "kind": "release", "theta0_deg": 40,
                                    "release_time": 0.4, "tilt": {"kind": "constant", "phi_deg": -8},
                                    "video": {"duration": 2.0, "time_offset": 0.3}}))
    run = tmp_path / "run"
    assert _cli("synth", "--tray", repo_root / "configs/trays/hardware.yaml", "--camera",
                repo_root / "configs/camera/kinect_v1.yaml", "--tilt", prof, "-o", run, "--noise", 3) == 0
    truth = read_artifact(run / "truth.h5", "synth", required=["theta", "pixel"])
    assert truth.units["theta"] == "rad" and truth.attrs["kind"] == "release"
    assert _cli("track", run / "video.mp4", "--debug-video", run / "debug.mp4") == 0
    art = read_artifact(run / "track.h5", "track",
                        required=["time", "pixel", "radius_px", "found", "theta", "phi", "ball_position"])
    assert art.units == {**art.units, "time": "s", "pixel": "px", "radius_px": "px", "found": "1",
                         "theta": "rad", "phi": "rad", "ball_position": "m"}
    assert art["found"].all() and np.abs(art["theta"] - truth["theta"]).max() < math.radians(1)
    assert (run / "debug.mp4").stat().st_size > 0
    # overriding the offset shifts the time axis
    assert _cli("track", run / "video.mp4", "--time-offset", 0.35, "-o", tmp_path / "t2.h5",
                "--centre", "mec") == 0
    assert read_artifact(tmp_path / "t2.h5")["time"][0] == pytest.approx(0.35)


def test_track_command_errors_exit_2(tmp_path, repo_root, capsys):
    prof = tmp_path / "p.yaml"
    prof.write_text(yaml.safe_dump({"name": "e", "theta0_deg": 20, "tilt": {"kind": "constant", "phi_deg": -8},
                                    "video": {"duration": 0.5, "time_offset": 0.1}}))
    run = tmp_path / "run"
    assert _cli("synth", "--tray", repo_root / "configs/trays/hardware.yaml", "--camera",
                repo_root / "configs/camera/kinect_v1.yaml", "--tilt", prof, "-o", run) == 0
    capsys.readouterr()
    manifest = run / "run.yaml"
    data = yaml.safe_load(manifest.read_text())
    manifest.write_text(yaml.safe_dump({**data, "hall": "missing.csv"}))
    assert _cli("track", run / "video.mp4") == 2
    err = capsys.readouterr().err
    assert "run.yaml: hall:" in err and "missing.csv" in err
    manifest.write_text(yaml.safe_dump(data))
    (tmp_path / "empty.mp4").write_bytes(b"")
    assert _cli("track", tmp_path / "empty.mp4", "--tray", run / "tray.yaml", "--camera",
                run / "camera.yaml", "--hall", run / "hall.csv", "--time-offset", 0) == 2
    assert "empty.mp4" in capsys.readouterr().err
    assert _cli("track", run / "video.mp4", "--time-offset", 5.0) == 2
    assert "covers" in capsys.readouterr().err
    # a debug video that cannot be written (a folder of that name): one line naming it
    (run / "debug.mp4").mkdir()
    assert _cli("track", run / "video.mp4", "-o", tmp_path / "t.h5", "--debug-video", run / "debug.mp4") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "debug.mp4" in err[0] and "debug video" in err[0]
    # synth again into the run's folder from the configs it holds: no copy onto itself
    assert _cli("synth", "--tray", run / "tray.yaml", "--camera", run / "camera.yaml", "--tilt", prof,
                "-o", run) == 0
    assert load_run(manifest).file("camera").stat().st_size > 0
