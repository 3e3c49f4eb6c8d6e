"""Fixtures of the gait tests."""

from __future__ import annotations

import pytest

from gait_samples import write_ps


@pytest.fixture(scope="session")
def ps_file(tmp_path_factory):
    """A periodic PS of amplitude 0.17 m, like the sample run's."""
    return write_ps(tmp_path_factory.mktemp("ps") / "ps.h5")
