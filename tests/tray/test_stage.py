"""`coretray simulate-tray` end to end: artifact layout and units, input resolution, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coretray_cli.cli import main
from coretray_cli.config.tray import load_tray
from coretray_cli.io.artifacts import Dataset, read_artifact, write_artifact
from coretray_cli.tray.dynamics import tray_dynamics
from coretray_cli.tray.tilt import SmoothTilt, counts_to_phi, phi_to_counts

REQUIRED = ["time", "theta", "theta_dot", "phi", "phi_dot", "phi_ddot", "tilt_torque",
            "ball_position", "events/time", "events/theta", "events/kind"]


@pytest.fixture(scope="module")
def tray_path(request):
    from pathlib import Path
    return Path(__file__).resolve().parents[2] / "configs" / "trays" / "hardware.yaml"


@pytest.fixture(scope="module")
def cfg(tray_path):
    return load_tray(tray_path)


@pytest.fixture
def hall_csv(tmp_path, cfg):
    """8 s of pumping tilt at 200 Hz as hall counts."""
    t = np.arange(0.0, 8.0, 0.005)
    omega = tray_dynamics(cfg).small_oscillation_omega(-0.1)
    counts = phi_to_counts(-0.1 + 0.1 * np.sin(2 * omega * t), cfg.hall)
    path = tmp_path / "hall.csv"
    lines = ["t,counts"] + [f"{a:.4f},{b:d}" for a, b in zip(t, counts)]
    path.write_text("\n".join(lines) + "\n")
    return path


def _run(args, capsys):
    with pytest.raises(SystemExit) as exc:
        main(args)
    out = capsys.readouterr()
    return exc.value.code, out.out, out.err


def _ok(args, capsys):
    try:
        main(args)
    except SystemExit as exc:  # typer may exit 0 explicitly
        assert exc.code in (0, None), capsys.readouterr().err
    return capsys.readouterr()


def test_simulate_tray_writes_the_documented_artifact(tmp_path, capsys, tray_path, hall_csv, cfg):
    out = tmp_path / "sim.h5"
    res = _ok(["simulate-tray", "--tray", str(tray_path), "--tilt", str(hall_csv), "-o", str(out),
               "--theta0-deg", "5", "--thetadot0", "4", "--c", "0.012"], capsys)
    assert "wrote" in res.out
    art = read_artifact(out, "simulate-tray", required=REQUIRED)
    units = {"time": "s", "theta": "rad", "theta_dot": "rad/s", "phi": "rad",
             "phi_dot": "rad/s", "phi_ddot": "rad/s^2", "tilt_torque": "N m",
             "ball_position": "m", "events/time": "s", "events/theta": "rad",
             "events/kind": "text"}
    for name, unit in units.items():
        assert art.units[name] == unit, name
    t = art["time"]
    np.testing.assert_allclose(t, np.arange(0.0, 8.0, 0.005)[: t.size], atol=1e-9)
    assert art["theta"][0] == pytest.approx(math.radians(5), abs=1e-15)
    assert art["ball_position"].shape == (t.size, 3)
    assert art.attrs["c"] == 0.012 and art.attrs["c_source"] == "--c"
    assert art.config["tray"]["name"] == "hardware"
    # the tilt written is the smoothed hall tilt, within half a hall count of the raw log
    raw = np.loadtxt(hall_csv, delimiter=",", skiprows=1)
    assert np.max(np.abs(art["phi"] - counts_to_phi(raw[:, 1], cfg.hall))) < \
        1.5 * cfg.hall.rad_per_count
    assert art["theta_dot"][0] == 4.0
    # thrown at 4 rad/s the ball reaches the ends: bounces recorded at the limits
    kinds = list(art["events/kind"])
    assert kinds.count("bounce") >= 1
    np.testing.assert_allclose(np.abs(art["events/theta"]), math.radians(80), atol=1e-12)


def test_damping_artifact_and_rate_and_interval(tmp_path, capsys, tray_path, hall_csv):
    damp = tmp_path / "damping.h5"
    write_artifact(damp, "fit-damping", {"c": Dataset(0.02, "N m s/rad"),
                                         "c_ci95": Dataset(np.array([0.018, 0.022]), "N m s/rad")})
    out = tmp_path / "sim.h5"
    _ok(["simulate-tray", "--tray", str(tray_path), "--tilt", str(hall_csv), "-o", str(out),
         "--theta0-deg", "-3", "--damping", str(damp), "--rate", "50", "--t-start", "1",
         "--t-end", "3"], capsys)
    art = read_artifact(out, "simulate-tray")
    np.testing.assert_allclose(art["time"], 1.0 + np.arange(101) / 50.0, atol=1e-12)
    assert art.attrs["c"] == 0.02 and art.attrs["c_source"] == str(damp)


def test_theta0_defaults_to_first_found_theta_of_a_track(tmp_path, capsys, tray_path, cfg):
    t = np.arange(0.0, 4.0, 1 / 30)
    found = t >= 0.5
    theta = np.where(found, 0.3, np.nan)
    track = tmp_path / "track.h5"
    write_artifact(track, "track", {"time": Dataset(t, "s"), "phi": Dataset(np.full(t.size, -0.1), "rad"),
                                    "theta": Dataset(theta, "rad"), "found": Dataset(found, "1")})
    out = tmp_path / "sim.h5"
    _ok(["simulate-tray", "--tray", str(tray_path), "--tilt", str(track), "-o", str(out)], capsys)
    art = read_artifact(out, "simulate-tray")
    k = int(np.argmax(found))
    assert art["time"][0] == pytest.approx(t[k])
    assert art["theta"][0] == pytest.approx(0.3)
    assert "first found theta" in art.attrs["theta0_source"]
    np.testing.assert_allclose(art["time"], t[k:], atol=1e-12)  # output at the frame times


@pytest.mark.parametrize("content, words", [
    ("t,phi\n0,0.1\n1,0.2\n", "at least 3"),
    ("time,phi\n0,0.1\n1,0.2\n2,0.3\n", "column is missing"),
    ("t,phi\n0,0.1\n1,nan\n2,0.3\n", "NaN"),
    ("t,phi\n0,0.1\n2,0.2\n1,0.3\n", "not strictly increasing"),
    ("t,counts\n0,1\n1,x\n2,3\n", "not a number"),
])
def test_bad_tilt_logs_exit_2_with_one_clear_line(tmp_path, capsys, tray_path, content, words):
    log = tmp_path / "bad.csv"
    log.write_text(content)
    out = tmp_path / "sim.h5"
    code, _, err = _run(["simulate-tray", "--tray", str(tray_path), "--tilt", str(log), "-o",
                         str(out), "--theta0-deg", "0"], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"coretray: error: {log}: ")
    assert words in lines[0] and "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize("extra, field", [
    (["--c", "0.1", "--damping", "x.h5"], "--c/--damping"),
    (["--c", "-0.1"], "--c"),
    (["--theta0-deg", "95"], "--theta0-deg"),
    (["--t-start", "5", "--t-end", "4"], "--t-start/--t-end"),
    (["--t-end", "100"], "--t-start/--t-end"),
    (["--method", "rk4"], "--method"),
    (["--tilt-cutoff-hz", "0"], "--tilt-cutoff-hz"),
])
def test_bad_options_exit_2(tmp_path, capsys, tray_path, hall_csv, extra, field):
    args = ["simulate-tray", "--tray", str(tray_path), "--tilt", str(hall_csv), "-o",
            str(tmp_path / "sim.h5")]
    if "--theta0-deg" not in extra:
        args += ["--theta0-deg", "0"]
    code, _, err = _run(args + extra, capsys)
    assert code == 2
    assert f"{field}: " in err and "Traceback" not in err


def test_csv_log_without_theta0_and_unreadable_inputs(tmp_path, capsys, tray_path, hall_csv):
    out = str(tmp_path / "sim.h5")
    code, _, err = _run(["simulate-tray", "--tray", str(tray_path), "--tilt", str(hall_csv),
                         "-o", out], capsys)
    assert code == 2 and f"{hall_csv}: --theta0-deg: " in err
    code, _, err = _run(["simulate-tray", "--tray", str(tray_path), "--tilt",
                         str(tmp_path / "none.csv"), "-o", out, "--theta0-deg", "0"], capsys)
    assert code == 2 and "file not found" in err
    wrong = tmp_path / "wrong.h5"
    write_artifact(wrong, "fit-ps", {"s": Dataset(np.linspace(0, 1, 5), "1")})
    code, _, err = _run(["simulate-tray", "--tray", str(tray_path), "--tilt", str(wrong), "-o",
                         out], capsys)
    assert code == 2 and "expected track" in err
    code, _, err = _run(["simulate-tray", "--tray", str(tray_path), "--tilt", str(hall_csv),
                         "-o", out, "--theta0-deg", "0", "--damping", str(wrong)], capsys)
    assert code == 2 and "expected fit-damping" in err


def test_stage_library_matches_direct_simulation(cfg, hall_csv):
    from coretray_cli.tray.simulate import simulate_tray
    from coretray_cli.tray.stage import run_simulate_tray
    from coretray_cli.tray.tilt import read_tilt_log

    log = read_tilt_log(hall_csv, cfg)
    run = run_simulate_tray(cfg, log, theta0=0.1)
    direct = simulate_tray(cfg, SmoothTilt(log.t, log.phi), log.t, 0.1)
    np.testing.assert_array_equal(run.result.theta, direct.theta)
    assert run.c == cfg.damping.c and run.c_source == "tray config damping.c"


def test_initial_from_a_track_of_a_moving_ball(tmp_path, capsys, tray_path, cfg, hall_csv):
    """--initial: the run starts at the first found frame with the ball's fitted rate."""
    from coretray_cli.tray.simulate import simulate_tray
    from coretray_cli.tray.tilt import read_tilt_log

    log = read_tilt_log(hall_csv, cfg)
    tilt = log.smooth()
    frames = 0.5 + np.arange(0, 6.0, 1 / 30)
    truth = simulate_tray(cfg, tilt, frames, math.radians(30.0), -1.5, derived=False).theta
    rng = np.random.default_rng(7)
    found = np.ones(frames.size, bool)
    found[[0, 1, 40]] = False
    meas = np.where(found, truth + rng.normal(0, math.radians(0.1), frames.size), np.nan)
    track = tmp_path / "track.h5"
    write_artifact(track, "track", {"time": Dataset(frames, "s"), "theta": Dataset(meas, "rad"),
                                    "found": Dataset(found, "1")})
    out = tmp_path / "sim.h5"
    _ok(["simulate-tray", "--tray", str(tray_path), "--tilt", str(hall_csv), "--initial",
         str(track), "--c", str(cfg.damping.c), "-o", str(out)], capsys)
    art = read_artifact(out, "simulate-tray")
    assert art["time"][0] == pytest.approx(frames[2])
    assert art.attrs["thetadot0"] == pytest.approx(
        simulate_tray(cfg, tilt, frames[:3], math.radians(30.0), -1.5).theta_dot[2], abs=0.01)
    sim_at_frames = np.interp(frames[found], art["time"], art["theta"])
    rms = math.degrees(np.sqrt(np.mean((sim_at_frames - truth[found]) ** 2)))
    assert rms < 0.25                      # deg over 6 s (0.1 deg tracking noise)
    code, _, err = _run(["simulate-tray", "--tray", str(tray_path), "--tilt", str(hall_csv),
                         "--initial", str(track), "--theta0-deg", "3", "-o", str(out)], capsys)
    assert code == 2 and "--initial" in err
