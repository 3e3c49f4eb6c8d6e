"""The command line as a user meets it: help, version, errors without tracebacks."""

import subprocess
import sys

import pytest


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "coretray_cli", *args], capture_output=True,
                          text=True, cwd=cwd)


def test_help_lists_every_stage():
    out = run("--help")
    assert out.returncode == 0
    for stage in ("track", "synth", "fit-damping", "simulate-tray", "fit-ps", "solve-gait",
                  "report", "export"):
        assert stage in out.stdout


def test_version():
    out = run("--version")
    assert out.returncode == 0 and out.stdout.startswith("coretray ")


@pytest.mark.parametrize("content", [None, b"", b"\x89HDF\r\n\x1a\n" + b"\0" * 100, b"not hdf5"])
def test_bad_artifact_is_one_line_exit_2(tmp_path, content):
    path = tmp_path / "bad.h5"
    if content is not None:
        path.write_bytes(content)
    out = run("export", str(path), "-o", str(tmp_path / "x"))
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("coretray: error: ") and "bad.h5" in lines[0]
    assert not (tmp_path / "x").exists()


def test_truncated_video_is_one_line_exit_2(tmp_path, repo):
    import shutil

    src = repo / "sample_runs" / "end_to_end"
    for name in ("run.yaml", "hall.csv", "tray.yaml", "camera.yaml"):
        shutil.copy(src / name, tmp_path / name)
    (tmp_path / "video.mp4").write_bytes((src / "video.mp4").read_bytes()[:2000])
    out = run("track", str(tmp_path / "video.mp4"), "-o", str(tmp_path / "track.h5"))
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "video.mp4" in lines[0] and "Traceback" not in out.stderr
    assert not (tmp_path / "track.h5").exists()
