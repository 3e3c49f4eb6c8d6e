"""Fixtures of the report tests (artifact factories live in report_factories.py)."""

from __future__ import annotations

import numpy as np
import pytest

from report_factories import write_sim, write_track


@pytest.fixture
def sim_track(tmp_path):
    """A linear-in-time simulation and a track with known per-frame differences.

    theta_sim(t) = 0.1 t + 0.02 (linear, so interpolation is exact); the track's
    frames are offset from the simulation's samples and differ by ``delta``;
    two frames are not found and one lies outside the simulated span.
    """
    ts = np.linspace(0.0, 10.0, 101)
    sim = write_sim(tmp_path / "sim.h5", ts, 0.1 * ts + 0.02, np.full_like(ts, -0.1))
    tm = np.arange(0.033, 10.5, 0.5)  # last frame (10.033 s) is outside the simulation
    rng = np.random.default_rng(1)
    delta = rng.normal(0.0, np.deg2rad(0.4), tm.size)
    found = np.ones(tm.size, bool)
    found[[3, 7]] = False
    track_dir = tmp_path / "end_to_end" / "out"
    track_dir.mkdir(parents=True)
    track = write_track(track_dir / "track.h5", tm, 0.1 * tm + 0.02 - delta,
                        np.full_like(tm, -0.1), found)
    use = found & (tm <= 10.0)
    expected_deg = np.rad2deg(np.sqrt(np.mean(delta[use] ** 2)))
    return sim, track, expected_deg, int(use.sum())
