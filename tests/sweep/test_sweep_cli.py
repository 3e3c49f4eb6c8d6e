"""`coretray sweep` on bad input: one line, the right exit status, nothing written."""

import json
import socket
import time

import pytest

from coretray_cli.cli import main
from sweep_data import REPO, small_spec, write_spec

EXAMPLE = REPO / "configs/sweeps/example.yaml"


def _run(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main([str(a) for a in argv])
    out = capsys.readouterr()
    return exc.value.code or 0, out.out, out.err


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_scheduler_that_does_not_answer_is_reported_within_10_s(tmp_path, capsys):
    out = tmp_path / "results"
    address = f"tcp://127.0.0.1:{_free_port()}"
    t0 = time.monotonic()
    code, _, err = _run(["sweep", EXAMPLE, "-o", out, "--scheduler", address], capsys)
    assert time.monotonic() - t0 < 10
    assert code == 1 and err.count("\n") == 1
    assert f"--scheduler: no Dask scheduler answers at {address} within 5 s" in err
    assert not out.exists()                                   # nothing half-written


def test_a_scheduler_file_names_a_scheduler(tmp_path, capsys):
    code, _, err = _run(["sweep", EXAMPLE, "-o", tmp_path / "r", "--scheduler", tmp_path / "none.json"],
                        capsys)
    assert code == 2 and "neither a scheduler address" in err
    bad = tmp_path / "scheduler.json"
    bad.write_text("{not json")
    code, _, err = _run(["sweep", EXAMPLE, "-o", tmp_path / "r", "--scheduler", bad], capsys)
    assert code == 2 and "not a Dask scheduler file" in err
    good = tmp_path / "good.json"
    good.write_text(json.dumps({"address": f"tcp://127.0.0.1:{_free_port()}"}))
    code, _, err = _run(["sweep", EXAMPLE, "-o", tmp_path / "r", "--scheduler", good,
                         "--workers", "2"], capsys)
    assert code == 2 and "--workers sizes a local cluster" in err
    assert not (tmp_path / "r").exists()


def test_axes_multiplying_past_max_tasks_need_yes(tmp_path, capsys):
    code, _, err = _run(["sweep", EXAMPLE, "-o", tmp_path / "r", "--max-tasks", "3"], capsys)
    assert code == 2 and "the axes multiply to 4 designs (tray.R 2 x tray.alpha.value_deg 2" in err
    assert "more than --max-tasks 3; pass --yes" in err and not (tmp_path / "r").exists()
    code, out, _ = _run(["sweep", EXAMPLE, "-o", tmp_path / "r", "--max-tasks", "3", "--yes",
                         "--dry-run"], capsys)
    assert code == 0 and out.count("tray.R=") == 4 and not (tmp_path / "r").exists()
    # a million designs are counted, not listed, before the refusal
    big = write_spec(tmp_path, small_spec(axes={"tray.R": {"start": 0.1, "stop": 0.3, "num": 1000},
                                                "tray.h": {"start": 0.0, "stop": 0.1, "num": 1000}}))
    t0 = time.monotonic()
    code, _, err = _run(["sweep", big, "-o", tmp_path / "r"], capsys)
    assert code == 2 and "2,000,000 designs" in err and "--max-tasks 10,000" in err
    assert time.monotonic() - t0 < 5


def test_an_output_folder_of_another_sweep_or_other_files_is_refused(tmp_path, capsys):
    other = tmp_path / "other"
    other.mkdir()
    manifest = other / "sweep.json"
    manifest.write_text(json.dumps({"name": "someone_else"}))
    code, _, err = _run(["sweep", EXAMPLE, "-o", other], capsys)
    assert code == 2 and "holds the results of another sweep ('someone_else', not 'example')" in err
    assert sorted(p.name for p in other.iterdir()) == ["sweep.json"]
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "notes.txt").write_text("mine")
    code, _, err = _run(["sweep", EXAMPLE, "-o", busy], capsys)
    assert code == 2 and "not empty and holds no sweep" in err
    (tmp_path / "file").write_text("x")
    code, _, err = _run(["sweep", EXAMPLE, "-o", tmp_path / "file"], capsys)
    assert code == 2 and "is not a folder" in err


def test_a_malformed_sweep_yaml_is_one_line(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text("name: x\naxes: {tray.R: [0.1,\n")
    code, _, err = _run(["sweep", path, "-o", tmp_path / "r"], capsys)
    assert code == 2 and err.startswith(f"coretray: error: {path}: line") and "malformed YAML" in err
    assert "Traceback" not in err


def test_report_sweep_needs_a_sweep_table(tmp_path, capsys):
    code, _, err = _run(["report", "-o", tmp_path / "figs", "--sweep", tmp_path], capsys)
    assert code == 2 and "no sweep table here" in err
