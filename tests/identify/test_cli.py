"""`coretray fit-ps` and `coretray fit-damping` on the command line: artifacts and refusals."""

import numpy as np
import pytest

from coretray_cli.cli import main
from coretray_cli.io.artifacts import Dataset, read_artifact, write_artifact


def _run(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    out = capsys.readouterr()
    return (exc.value.code or 0), out.out, out.err


def _track(path, t, x, found=None, stage="track"):
    pos = np.column_stack([x, 0.3 + 0 * x, 0.0 * x])
    data = {"time": Dataset(t, "s"), "ball_position": Dataset(pos, "m")}
    if found is not None:
        data["found"] = Dataset(found, "1")
    return write_artifact(path, stage, data, command="test")


def test_fit_ps_writes_the_artifact_and_lists_round_trips(tmp_path, capsys):
    t = np.arange(0.0, 14.0, 1 / 30)
    x = 0.18 * np.sin(2 * np.pi * t / 3.0)
    found = np.ones(t.size, bool)
    found[::17] = False
    x[~found] = 5.0                      # garbage where the ball was not found
    src = _track(tmp_path / "track.h5", t, x, found)
    code, out, err = _run(["fit-ps", str(src), "-o", str(tmp_path / "ps.h5"), "--cycle", "1"], capsys)
    assert code == 0, err
    art = read_artifact(tmp_path / "ps.h5", "fit-ps", required=["coefficients", "s", "x"])
    assert art.attrs["form"] == "periodic" and art.attrs["cycle_index"] == 1
    n = art["round_trips/start_time"].size
    assert n == 4 and out.count(" s to ") == n      # maxima at 0.75, 3.75, ..., 12.75 s
    assert float(art["cycle_duration"]) == pytest.approx(3.0, abs=0.01)
    assert art.attrs["cycle_start_time"] == pytest.approx(0.75 + 3.0, abs=0.01)
    assert np.all(art["x"] < 1.0)       # not-found frames left out
    assert art.units["coefficients"] == "m"
    c = art["coefficients"]
    assert abs(np.sum(c[1:])) < 1e-12   # PS(1) = PS(0)


def test_fit_ps_reads_a_simulate_tray_artifact(tmp_path, capsys, pumped_run):
    sim = pumped_run
    src = write_artifact(tmp_path / "sim.h5", "simulate-tray", {
        "time": Dataset(sim.time, "s"), "theta": Dataset(sim.theta, "rad"),
        "phi": Dataset(sim.phi, "rad"), "ball_position": Dataset(sim.ball_position, "m")},
        command="test")
    out_path = tmp_path / "ps.h5"
    code, out, err = _run(["fit-ps", str(src), "-o", str(out_path), "--form", "unconstrained",
                           "--start", "rear"], capsys)
    assert code == 0, err
    art = read_artifact(out_path, "fit-ps")
    assert art.attrs["form"] == "unconstrained" and art.attrs["start_end"] == "rear"
    t0, t1 = art.attrs["cycle_start_time"], art.attrs["cycle_end_time"]
    # the fitted trip starts and ends at the rear end: x minimal, thetadot = 0
    for tt in (t0, t1):
        i = int(np.argmin(np.abs(sim.time - tt)))
        assert sim.ball_position[i, 0] < 0 and abs(sim.theta_dot[i]) < 0.05
    assert float(art["r_squared"]) > 0.99
    c = art["coefficients"]
    np.testing.assert_allclose(np.polynomial.polynomial.polyval(art["s"], c), art["x_fit"])


def test_fit_ps_refuses_bad_input(tmp_path, capsys):
    t = np.arange(0.0, 1.2, 1 / 30)
    src = _track(tmp_path / "short.h5", t, 0.18 * np.sin(2 * np.pi * t / 3.0))
    code, _, err = _run(["fit-ps", str(src), "-o", str(tmp_path / "ps.h5")], capsys)
    assert code == 2 and "no complete round trip" in err and "short.h5" in err
    assert "Traceback" not in err
    other = write_artifact(tmp_path / "other.h5", "fit-damping", {"c": Dataset(0.01, "N m s/rad")})
    code, _, err = _run(["fit-ps", str(other), "-o", str(tmp_path / "ps.h5")], capsys)
    assert code == 2 and "'fit-damping' artifact" in err
    t = np.arange(0.0, 14.0, 1 / 30)
    src = _track(tmp_path / "ok.h5", t, 0.18 * np.sin(2 * np.pi * t / 3.0))
    code, _, err = _run(["fit-ps", str(src), "-o", str(tmp_path / "ps.h5"), "--form", "cubic"], capsys)
    assert code == 2 and "--form" in err
    assert not (tmp_path / "ps.h5").exists()


TRAY_YAML = """\
name: hardware
ball: {mass: 1.1, radius: 0.05715, radius_of_gyration: null}
tray: {R: 0.20, h: 0.05, theta_limits_deg: [-80, 80], restitution: 0.3, alpha: {value_deg: 30}}
damping: {c: 0.01}
gravity: 9.81
hall: {counts_per_motor_rev: 24, gear_ratio: 264}
"""


def _release_track(path, t, theta, phi):
    found = np.isfinite(theta)
    R = 0.20
    pos = np.column_stack([R * np.sin(theta), R * (1 + np.cos(theta)), 0.05 + 0 * theta])
    return write_artifact(path, "track", {
        "time": Dataset(t, "s"), "theta": Dataset(theta, "rad"), "phi": Dataset(phi, "rad"),
        "found": Dataset(found, "1"), "ball_position": Dataset(pos, "m")}, command="test")


def test_fit_damping_writes_c_from_a_track_artifact(tmp_path, capsys):
    from coretray_cli.identify.damping import ConstantTilt
    from coretray_cli.config.tray import load_tray
    from coretray_cli.tray.simulate import simulate_tray

    tray = tmp_path / "tray.yaml"
    tray.write_text(TRAY_YAML)
    phi = np.radians(-8.0)
    t = np.arange(0.0, 8.0, 1 / 30)
    tau = np.concatenate([[0.0], t[t > 0.5] - 0.5])
    sim = simulate_tray(load_tray(tray), ConstantTilt(phi), tau, 0.6, 0.0, 0.015)
    theta = np.concatenate([np.full(np.sum(t <= 0.5), 0.6), np.asarray(sim.theta)[1:]])
    theta += np.random.default_rng(2).normal(0, np.radians(0.3), t.size)
    theta[::23] = np.nan
    src = _release_track(tmp_path / "release.h5", t, theta, np.full(t.size, phi))
    code, out, err = _run(["fit-damping", str(src), "--tray", str(tray), "-o",
                           str(tmp_path / "damping.h5")], capsys)
    assert code == 0, err
    art = read_artifact(tmp_path / "damping.h5", "fit-damping",
                        required=["c", "c_ci95", "theta_fitted", "theta_measured", "time"])
    assert float(art["c"]) == pytest.approx(0.015, rel=0.03)
    lo, hi = art["c_ci95"]
    assert lo < float(art["c"]) < hi and art.units["c"] == "N m s/rad"
    assert float(art["release_time"]) == pytest.approx(0.5, abs=0.02)
    assert "c = " in out


def test_fit_damping_refuses_bad_input(tmp_path, capsys):
    tray = tmp_path / "tray.yaml"
    tray.write_text(TRAY_YAML)
    t = np.arange(0.0, 8.0, 1 / 30)
    still = 0.5 + np.random.default_rng(3).normal(0, np.radians(0.3), t.size)
    src = _release_track(tmp_path / "still.h5", t, still, np.full(t.size, np.radians(-8.0)))
    out_path = tmp_path / "damping.h5"
    code, _, err = _run(["fit-damping", str(src), "--tray", str(tray), "-o", str(out_path)], capsys)
    assert code == 2 and "still.h5: theta: the ball never moves" in err
    other = write_artifact(tmp_path / "ps.h5", "fit-ps", {"coefficients": Dataset(np.zeros(6), "m")})
    code, _, err = _run(["fit-damping", str(other), "--tray", str(tray), "-o", str(out_path)], capsys)
    assert code == 2 and "'fit-ps' artifact" in err
    code, _, err = _run(["fit-damping", str(src), "--tray", str(tmp_path / "none.yaml"), "-o",
                         str(out_path)], capsys)
    assert code == 2 and "none.yaml" in err
    assert not out_path.exists() and "Traceback" not in err
