"""Fixtures of the gait tests: sample-like PS artifacts, written the way `fit-ps` writes them."""

from __future__ import annotations

import numpy as np
import pytest

from coretray_cli.io.artifacts import Dataset, write_artifact


def periodic_fit(A: float, n: int = 200, periodic: bool = True) -> np.ndarray:
    """5th-order fit of the ball's round trip ``-A cos(2 pi s)`` (optionally with PS(0)=PS(1), PS'(0)=PS'(1))."""
    s = np.linspace(0.0, 1.0, n)
    y = -A * np.cos(2 * np.pi * s) + (0.0 if periodic else 0.02 * s)
    V = np.vander(s, 6, increasing=True)
    if not periodic:
        return np.linalg.lstsq(V, y, rcond=None)[0]
    C = np.array([[0, 1, 1, 1, 1, 1], [0, 0, 2, 3, 4, 5]], float)
    K = np.block([[V.T @ V, C.T], [C, np.zeros((2, 2))]])
    return np.linalg.solve(K, np.concatenate([V.T @ y, [0.0, 0.0]]))[:6]


def write_ps(path, A: float = 0.17, periodic: bool = True, duration: float = 2.5):
    c = periodic_fit(A, periodic=periodic)
    s = np.linspace(0, 1, 50)
    write_artifact(path, "fit-ps", {"coefficients": Dataset(c, "m"), "cycle_duration": Dataset(duration, "s"),
                                    "s": Dataset(s, "1"), "x": Dataset(-A * np.cos(2 * np.pi * s), "m")},
                   attrs={"form": "periodic" if periodic else "unconstrained"})
    return path




@pytest.fixture(scope="session")
def ps_file(tmp_path_factory):
    """A periodic PS of amplitude 0.17 m, like the sample run's."""
    return write_ps(tmp_path_factory.mktemp("ps") / "ps.h5")


@pytest.fixture
def ps_writer():
    """``write_ps(path, A=0.17, periodic=True, duration=2.5)`` -> path of a fit-ps artifact."""
    return write_ps


@pytest.fixture
def ps_fit():
    """``periodic_fit(A, periodic=True)`` -> the 6 PS coefficients (m)."""
    return periodic_fit
