"""Fixtures of the vision tests: the hardware tray, the Kinect camera, a small camera."""

from __future__ import annotations

import numpy as np
import pytest

from coretray_cli.config.camera import CameraConfig, load_camera, look_at
from coretray_cli.config.tray import load_tray
from coretray_cli.tray.geometry import TrayGeometry


@pytest.fixture(scope="session")
def tray_cfg(repo_root):
    return load_tray(repo_root / "configs/trays/hardware.yaml")


@pytest.fixture(scope="session")
def geometry(tray_cfg):
    return TrayGeometry(tray_cfg)


@pytest.fixture(scope="session")
def kinect(repo_root):
    return load_camera(repo_root / "configs/camera/kinect_v1.yaml")


@pytest.fixture(scope="session")
def repo_root():
    from pathlib import Path
    return Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def distorted() -> CameraConfig:
    """The Kinect pose with a noticeable barrel distortion, for the distortion paths."""
    width, height, f = 640, 480, 525.0
    return CameraConfig(width=width, height=height, fx=f, fy=f * 1.002, cx=width / 2 - 0.5 + 3.0,
                        cy=height / 2 - 0.5 - 2.0,
                        distortion={"k1": -0.12, "k2": 0.05, "p1": 0.001, "p2": -0.0008, "k3": 0.0},
                        world_from_camera=look_at((0.0, -0.1, 0.6), (0.0, 0.32, 0.0)))


@pytest.fixture(scope="session")
def ball_at(geometry):
    """theta, phi (rad) -> ball centres (N,3, m): docs/model.md's path, world = Rx(phi) p(theta)."""
    return lambda theta, phi: geometry.ball_center_world(np.atleast_1d(theta), np.atleast_1d(phi))
