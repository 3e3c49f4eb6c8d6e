"""The whole identification chain: synth (video + hall log) -> track -> fit-damping."""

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


def test_c_from_a_rendered_release_video_within_10_percent(repo, tmp_path, capsys):
    c_true = 0.02        # the fit starts from the config's c = 0.01
    tray = yaml.safe_load((repo / "configs/trays/hardware.yaml").read_text())
    tray["damping"]["c"] = c_true
    (tmp_path / "truth_tray.yaml").write_text(yaml.safe_dump(tray))
    cam = yaml.safe_load((repo / "configs/camera/kinect_v1.yaml").read_text())
    cam.update(width=320, height=240, fx=262.5, fy=262.5, cx=159.5, cy=119.5)   # half resolution
    cam["detection"]["min_area_px"] = 10
    (tmp_path / "camera.yaml").write_text(yaml.safe_dump(cam))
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
