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
