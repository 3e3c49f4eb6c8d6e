"""The whole identification chain: synth (video + hall log) -> track -> fit-damping / fit-ps.

Half-resolution (320 x 240) renders of the shipped profiles keep these fast.
"""

import numpy as np
import pytest
import yaml

from coretray_cli.cli import main
from coretray_cli.io.artifacts import read_artifact


def _run(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main([str(a) for a in argv])
    out = capsys.readouterr()
    assert (exc.value.code or 0) == 0, out.err
    return out.out


def _half_res_camera(repo, path):
    cam = yaml.safe_load((repo / "configs/camera/kinect_v1.yaml").read_text())
    cam.update(width=320, height=240, fx=262.5, fy=262.5, cx=159.5, cy=119.5)
    cam["detection"]["min_area_px"] = 10
    path.write_text(yaml.safe_dump(cam))
    return path


@pytest.mark.slow
def test_c_from_a_rendered_release_video_within_10_percent(repo, tmp_path, capsys):
    c_true = 0.02        # the fit starts from the config's c = 0.01
    tray = yaml.safe_load((repo / "configs/trays/hardware.yaml").read_text())
    tray["damping"]["c"] = c_true
    (tmp_path / "truth_tray.yaml").write_text(yaml.safe_dump(tray))
    _half_res_camera(repo, tmp_path / "camera.yaml")
    run = tmp_path / "run"
    _run(["synth", "--tray", tmp_path / "truth_tray.yaml", "--camera", tmp_path / "camera.yaml",
          "--tilt", repo / "configs/tilt/release.yaml", "-o", run, "--duration", "8"], capsys)
    _run(["track", run / "video.mp4", "-o", run / "track.h5"], capsys)
    _run(["fit-damping", run / "track.h5", "--tray", repo / "configs/trays/hardware.yaml",
          "-o", tmp_path / "damping.h5"], capsys)
    fit = read_artifact(tmp_path / "damping.h5", "fit-damping")
    c = float(fit["c"])
    assert c == pytest.approx(c_true, rel=0.10)
    lo, hi = fit["c_ci95_ar1"]
    assert lo <= c_true <= hi
    profile = yaml.safe_load((repo / "configs/tilt/release.yaml").read_text())
    assert float(fit["release_time"]) == pytest.approx(profile["release_time"], abs=1 / 30)
    assert float(fit["theta0"]) == pytest.approx(np.radians(profile["theta0_deg"]), abs=np.radians(0.5))
    # the fitted swing follows the rendered truth frame by frame
    truth = read_artifact(run / "truth.h5")
    np.testing.assert_allclose(fit["time"], truth["time"], atol=1e-9)
    assert np.degrees(np.sqrt(np.mean((fit["theta_fitted"] - truth["theta"]) ** 2))) < 0.5


@pytest.mark.slow
def test_round_trips_of_a_rendered_end_to_end_video_match_the_truth(repo, tmp_path, capsys):
    run = tmp_path / "run"
    _run(["synth", "--tray", repo / "configs/trays/hardware.yaml", "--camera",
          _half_res_camera(repo, tmp_path / "camera.yaml"), "--tilt",
          repo / "configs/tilt/end_to_end.yaml", "-o", run, "--duration", "9"], capsys)
    _run(["track", run / "video.mp4", "-o", run / "track.h5"], capsys)
    out = _run(["fit-ps", run / "track.h5", "-o", tmp_path / "ps.h5"], capsys)
    ps = read_artifact(tmp_path / "ps.h5", "fit-ps")
    truth = read_artifact(run / "truth.h5")
    t, w = truth["time"], truth["theta_dot"]
    k = np.flatnonzero(np.sign(w[1:]) != np.sign(w[:-1]))
    reversals = t[k] - w[k] * (t[k + 1] - t[k]) / (w[k + 1] - w[k])
    found = ps["turning_points/time"]
    err = np.array([f - reversals[np.argmin(np.abs(reversals - f))] for f in found])
    assert found.size >= 6 and np.max(np.abs(err)) < 0.015      # under half a frame
    starts, ends = ps["round_trips/start_time"], ps["round_trips/end_time"]
    assert starts.size >= 3 and out.count(" s to ") == starts.size
    np.testing.assert_allclose(starts[1:], ends[:-1])
    # between its two ends each round trip holds exactly one true reversal: the far end
    for a, b in zip(starts, ends):
        assert np.sum((reversals > a + 0.05) & (reversals < b - 0.05)) == 1
    assert float(ps["r_squared"]) > 0.98
