"""coretray_cli.io.compare: what counts as the same artifact, video, or sample run."""

from __future__ import annotations

import json
import shutil

import cv2
import numpy as np
import pytest

from coretray_cli.io.artifacts import Dataset, write_artifact
from coretray_cli.io.compare import (Tolerance, compare_artifacts, compare_runs, compare_videos,
                                     main)


def artifact(path, theta=None, *, attrs=None, group_attrs=None, inputs=(),
             command="coretray test", extra=None):
    """A small track-like artifact with a wall-clock dataset, group attribute and JSON key."""
    theta = np.array([0.1, 0.2, np.nan, 0.4]) if theta is None else theta
    data = {"theta": Dataset(theta, "rad"), "found": Dataset(np.isfinite(theta), "1"),
            "kind": Dataset(np.array(["a", "b"], dtype=object), "text"),
            "summary/solve_time_s": Dataset(np.array([1.5]), "s")}
    data.update(extra or {})
    return write_artifact(path, "track", data, attrs={"n": 3, "second_pass": {"time_s": 2.0, "k": 1},
                                                        **(attrs or {})},
                          group_attrs=group_attrs or {"summary": {"solve_time_s": 1.0}},
                          inputs=inputs, command=command)


def test_same_inputs_same_artifact_apart_from_wall_clock(tmp_path, monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1000000000")
    a = artifact(tmp_path / "a.h5")
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1000000999")
    b = artifact(tmp_path / "b.h5", attrs={"second_pass": {"time_s": 9.0, "k": 1}},
                 group_attrs={"summary": {"solve_time_s": 7.0}},
                 extra={"summary/solve_time_s": Dataset(np.array([8.0]), "s")})
    assert compare_artifacts(a, b) == []
    every = compare_artifacts(a, b, ignore=())
    assert any(line.startswith("@created") for line in every)
    assert any(line.startswith("summary/solve_time_s") for line in every)
    assert any(line.startswith("summary@solve_time_s") for line in every)
    assert any(line.startswith("@second_pass") and "time_s" in line for line in every)


def test_a_changed_number_nan_or_attribute_is_found(tmp_path):
    a = artifact(tmp_path / "a.h5")
    theta = np.array([0.1, 0.2, np.nan, 0.4])
    b = artifact(tmp_path / "b.h5", theta + np.array([0, 1e-15, 0, 0]))
    assert [d.split(":")[0] for d in compare_artifacts(a, b)] == ["theta"]
    assert compare_artifacts(a, b, Tolerance(rtol=0, atol=1e-14)) == []
    c = artifact(tmp_path / "c.h5", np.array([0.1, 0.2, 0.3, 0.4]))
    diffs = compare_artifacts(a, c)
    assert any(d.startswith("theta: NaN") for d in diffs) and any(d.startswith("found") for d in diffs)
    d = artifact(tmp_path / "d.h5", attrs={"n": 4})
    assert compare_artifacts(a, d) == ["@n: 1 of 1 values differ"]
    e = artifact(tmp_path / "e.h5", attrs={"second_pass": {"time_s": 2.0, "k": 2}})
    assert compare_artifacts(a, e)[0].startswith("@second_pass: k")
    f = artifact(tmp_path / "f.h5", extra={"more": Dataset(np.zeros(2), "m")})
    assert compare_artifacts(a, f) == ["more: only in new"]


def test_the_bound_is_normwise_over_the_dataset(tmp_path):
    """A fit's small coefficient may move by as much as its large ones (ps.h5 under other
    BLAS kernels: 1.26e-12 on 0.243 beside 3.5e-12 on 12.35)."""
    ref = np.array([0.20210202, -6.02194685, 12.35131302, 0.24334165])
    a = artifact(tmp_path / "a.h5", extra={"c": Dataset(ref, "m")})
    b = artifact(tmp_path / "b.h5", extra={"c": Dataset(ref + [0, -1.1e-12, 3.3e-12, 1.26e-12], "m")})
    assert compare_artifacts(a, b, Tolerance(1e-12, 1e-12)) == []
    c = artifact(tmp_path / "c.h5", extra={"c": Dataset(ref + [0, 0, 2e-11, 0], "m")})
    assert compare_artifacts(a, c, Tolerance(1e-12, 1e-12))[0].startswith("c: 1 of 4 values differ")


def test_command_and_inputs_count_unless_written_elsewhere(tmp_path):
    cfg = tmp_path / "tray.yaml"
    cfg.write_text("a: 1\n")
    up = artifact(tmp_path / "up.h5")
    a = artifact(tmp_path / "a.h5", inputs=[cfg, up], command="coretray x -o a.h5")
    up2 = artifact(tmp_path / "up2.h5", command="coretray other")  # other bytes, same data
    shutil.copy(up2, up)
    b = artifact(tmp_path / "b.h5", inputs=[cfg, up], command="coretray x -o b.h5")
    assert [d.split(":")[0] for d in compare_artifacts(a, b)] == ["@command"]
    assert compare_artifacts(a, b, place=False) == []
    cfg.write_text("a: 2\n")  # a non-artifact input with other content is a difference
    c = artifact(tmp_path / "c.h5", inputs=[cfg, up], command="coretray x -o a.h5")
    assert compare_artifacts(a, c, place=False) == ["@inputs: input %s: other content (SHA-256)" % cfg]


def test_source_date_epoch_gives_the_same_bytes(tmp_path, monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    a = artifact(tmp_path / "a.h5").read_bytes()
    b = artifact(tmp_path / "b.h5").read_bytes()
    assert a == b
    import h5py
    with h5py.File(tmp_path / "a.h5") as h5:
        assert h5.attrs["created"] == "2023-11-14T22:13:20+00:00"
        software = json.loads(h5.attrs["software"])
    assert {"python", "numpy", "scipy", "casadi", "h5py", "cpu_kernels"} <= set(software)


def test_bad_source_date_epoch_is_one_line(tmp_path, monkeypatch):
    from coretray_cli.errors import InputError
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "yesterday")
    with pytest.raises(InputError, match="SOURCE_DATE_EPOCH"):
        artifact(tmp_path / "a.h5")
    assert not (tmp_path / "a.h5").exists()


def write_video(path, frames, fps=30):
    h, w = frames[0].shape[:2]
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    for f in frames:
        vw.write(f)
    vw.release()
    return path


def test_videos_compared_as_decoded_frames(tmp_path):
    rng = np.random.default_rng(0)
    frames = [np.clip(rng.normal(128, 30, (64, 96, 3)), 0, 255).astype(np.uint8) for _ in range(5)]
    a = write_video(tmp_path / "a.mp4", frames)
    b = write_video(tmp_path / "b.mp4", frames)
    assert compare_videos(a, b) == []
    changed = [f.copy() for f in frames]
    changed[3][10:30, 10:40] = 255 - changed[3][10:30, 10:40]
    c = write_video(tmp_path / "c.mp4", changed)
    diffs = compare_videos(a, c)
    assert len(diffs) == 1 and "first at frame 3" in diffs[0]
    d = write_video(tmp_path / "d.mp4", frames[:4])
    assert compare_videos(a, d) == ["4 frames, the reference has more"]


def test_sample_runs_compared_file_by_file(tmp_path, capsys):
    ref, new = tmp_path / "ref", tmp_path / "new"
    for root in (ref, new):
        (root / "run" / "out").mkdir(parents=True)
        (root / "run" / "hall.csv").write_text("t,counts\n0,1\n")
        artifact(root / "run" / "truth.h5")
    (new / "run" / "out" / "track.h5").write_text("intermediate, not compared")
    (ref / "run" / "ps.h5").write_text("committed but not regenerated")
    results = {r.name: r for r in compare_runs(ref, new)}
    assert results["run/hall.csv"].differences == []
    assert results["run/truth.h5"].differences == []
    assert results["run/ps.h5"].differences == ["not regenerated"]
    assert "run/out/track.h5" not in results
    assert main([str(ref), str(new)]) == 1
    (ref / "run" / "ps.h5").unlink()
    assert main([str(ref), str(new)]) == 0
    (new / "run" / "hall.csv").write_text("t,counts\n0,2\n")
    assert main([str(ref), str(new)]) == 1
    out = capsys.readouterr().out
    assert "DIFF run/hall.csv" in out and "line 2" in out
    assert main([str(ref), str(tmp_path / "missing")]) == 2
