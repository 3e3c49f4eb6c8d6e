"""Camera config: the shipped Kinect file and the checks on unphysical values."""

import numpy as np
import pytest
import yaml

from coretray_cli.config.camera import load_camera, look_at
from coretray_cli.errors import InputError


def test_kinect_v1_config(repo):
    cfg = load_camera(repo / "configs/camera/kinect_v1.yaml")
    assert (cfg.width, cfg.height, cfg.fx, cfg.fy, cfg.cx, cfg.cy) == (640, 480, 525, 525, 319.5, 239.5)
    assert cfg.distortion.is_zero
    # it is the documented look-at pose
    assert np.allclose(np.asarray(cfg.world_from_camera), look_at((0, -0.1, 0.6), (0, 0.32, 0)), atol=1e-6)
    assert cfg.ball_colour.hsv_lower[0] < cfg.ball_colour.hsv_upper[0]


def _write(tmp_path, repo, **changes):
    data = yaml.safe_load((repo / "configs/camera/kinect_v1.yaml").read_text())
    for key, value in changes.items():
        node = data
        *path, last = key.split(".")
        for p in path:
            node = node[p]
        node[last] = value
    p = tmp_path / "cam.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


ROT = [[1, 0, 0, 0], [0, 0.8, 0.6, 0], [0, -0.6, 0.8, 0.5], [0, 0, 0, 1]]


@pytest.mark.parametrize("key, value, field, reason", [
    ("fx", -525.0, "fx", "focal length must be > 0 px"),
    ("fy", 0.0, "fy", "focal length must be > 0 px"),
    ("cx", 700.0, "", "principal point"),
    ("world_from_camera", [[1, 0, 0, 0], [0, 0.8, 0.6, 0], [0, -0.6, 0.9, 0.5], [0, 0, 0, 1]], "", "not orthonormal"),
    ("world_from_camera", [[-1, 0, 0, 0], [0, 0.8, 0.6, 0], [0, -0.6, 0.8, 0.5], [0, 0, 0, 1]], "", "det -1"),
    ("world_from_camera", ROT[:3] + [[0, 0, 1, 1]], "", "last row"),
    ("world_from_camera", ROT[:3], "", "4x4"),
    ("ball_colour.hsv_upper", [200, 255, 255], "ball_colour", "hue must be in 0..179"),
    ("detection.morph_kernel_px", 4, "detection.morph_kernel_px", "must be odd"),
    ("detection.radius_tolerance", 1.5, "detection.radius_tolerance", "less than 1"),
    ("lens", 1, "lens", "unknown key"),
])
def test_bad_camera_values_are_named(tmp_path, repo, key, value, field, reason):
    p = _write(tmp_path, repo, **{key: value})
    with pytest.raises(InputError) as info:
        load_camera(p)
    msg = info.value.message
    assert msg.startswith(str(p)) and reason in msg and field in msg


def test_good_rotation_accepted(tmp_path, repo):
    cfg = load_camera(_write(tmp_path, repo, world_from_camera=ROT))
    assert np.allclose(cfg.position, [0, 0, 0.5])
