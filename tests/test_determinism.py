"""The same inputs give the same artifacts, stage by stage, and synth's truth does not
depend on rounding.

Every stage runs twice on small inputs (tests/determinism_pipeline.py): once in this
process, once in a fresh one (other hash seed, no caches shared). The artifacts must be
equal bit for bit apart from the wall-clock times listed in
:data:`coretray_cli.io.compare.WALL_CLOCK`; the other files (video, hall log, run.yaml,
CSV tables) byte for byte.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import determinism_pipeline as pipeline
from coretray_cli.io.compare import WALL_CLOCK, comparable_inputs, compare_artifacts

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("determinism")
    a, b = base / "a", base / "b"
    pipeline.run_pipeline(a)
    proc = subprocess.run([sys.executable, str(Path(pipeline.__file__)), str(b)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return a, b


@pytest.mark.parametrize("stage,name", [(s, n) for s, names in pipeline.ARTIFACTS.items()
                                        for n in names])
def test_artifact_is_the_same_apart_from_wall_clock(runs, stage, name):
    a, b = runs
    assert compare_artifacts(a / name, b / name) == []


@pytest.mark.parametrize("stage,name", [(s, n) for s, names in pipeline.ARTIFACTS.items()
                                        for n in names])
def test_only_the_documented_attributes_differ(runs, stage, name):
    """Compared with nothing ignored, whatever differs is a wall-clock time."""
    a, b = runs
    for line in compare_artifacts(a / name, b / name, ignore=()):
        where, rest = line.split(": ", 1)
        item = where.split("@")[-1].split("/")[-1]
        json_key = f"{item}/{rest.split(':')[0]}"  # "@second_pass: time_s: ..."
        assert item in WALL_CLOCK or json_key in WALL_CLOCK, line


@pytest.mark.parametrize("name", ["video.mp4", "hall.csv", "run.yaml", "tray.yaml", "camera.yaml"])
def test_synth_files_are_the_same_bytes(runs, name):
    a, b = runs
    assert (a / "synth" / name).read_bytes() == (b / "synth" / name).read_bytes()


def test_csv_export_is_the_same(runs):
    a, b = runs
    assert (a / "sim_csv/data.csv").read_bytes() == (b / "sim_csv/data.csv").read_bytes()
    meta_a, meta_b = (json.loads((r / "sim_csv/metadata.json").read_text()) for r in runs)
    for meta in (meta_a, meta_b):
        meta["attrs"].pop("created")
        meta["attrs"]["inputs"] = comparable_inputs(meta["attrs"]["inputs"])
    assert meta_a == meta_b


def test_mat_export_is_the_same_apart_from_its_header_and_created(runs):
    from scipy.io import loadmat

    a, b = (loadmat(r / "gait.mat", simplify_cells=True) for r in runs)
    for m in (a, b):
        for key in ("__header__", "__version__", "__globals__"):
            m.pop(key)
        for key in ("created", "build_time_s"):
            m["attrs"].pop(key)
        m["attrs"]["second_pass"] = json.loads(m["attrs"]["second_pass"])
        m["attrs"]["second_pass"].pop("time_s")
        m["attrs"]["inputs"] = comparable_inputs(m["attrs"]["inputs"])
        m["summary"].pop("solve_time_s")

    def same(x, y):
        if isinstance(x, dict):
            return x.keys() == y.keys() and all(same(x[k], y[k]) for k in x)
        return np.array_equal(np.asarray(x), np.asarray(y), equal_nan=np.asarray(x).dtype.kind == "f")
    assert same(a, b)


class _OneUlp:
    """The profile's tilt with 10 % of its samples moved by one ulp (as another CPU's
    kernels might round them)."""

    def __init__(self, base, seed):
        self.base, self.seed = base, seed

    def phi(self, t):
        p = np.asarray(self.base.phi(t), float)
        flip = np.random.default_rng(self.seed).random(p.shape) < 0.1
        return np.where(flip, np.nextafter(p, np.inf), p)

    def phi_dot(self, t):
        return self.base.phi_dot(t)

    def phi_ddot(self, t):
        return self.base.phi_ddot(t)


def test_synth_truth_does_not_depend_on_rounding(repo):
    """A one-ulp change of the pumped run's tilt moves its 14 s truth by < 1e-9 rad
    (5e-11 measured; at simulate-tray's default rtol 1e-9 it moved by 4e-7 rad and 27
    frames of the sample video decoded up to 23 DN apart)."""
    from coretray_cli.config.tilt_profile import load_tilt_profile
    from coretray_cli.config.tray import load_tray
    from coretray_cli.vision.synth import simulate_profile, tilt_input

    tray = load_tray(repo / "configs/trays/hardware.yaml")
    prof = load_tilt_profile(repo / "configs/tilt/end_to_end.yaml")
    t = prof.video.time_offset + np.arange(prof.n_frames) / prof.video.fps
    tilt = tilt_input(prof, tray)
    ref = simulate_profile(prof, tray, t, tilt).theta
    moved = simulate_profile(prof, tray, t, _OneUlp(tilt, 0)).theta
    assert np.ptp(ref) > 2.5  # the pumped run: end to end, about +-75 deg
    assert 0 < np.max(np.abs(moved - ref)) < 1e-9
