"""Names in titles come from the artifacts' recorded configs and paths."""

import numpy as np
import pytest

from coretray_cli.errors import InputError
from coretray_cli.io.artifacts import Dataset, read_artifact, write_artifact
from coretray_cli.report import sources


def _art(path, config, stage="simulate-tray", attrs=None):
    write_artifact(path, stage, {"time": Dataset(np.array([0.0, 1.0]), "s")}, config=config,
                   attrs=attrs or {}, command="test")
    return read_artifact(path)


def test_tray_name_and_damping_from_flat_or_nested_config(tmp_path):
    flat = _art(tmp_path / "a.h5", {"name": "hardware", "damping": {"c": 0.02}})
    assert sources.tray_name(flat) == "hardware" and sources.damping_c(flat) == 0.02
    nested = _art(tmp_path / "b.h5", {"tray": {"name": "large_radius", "damping": {"c": 0.5}},
                                      "tilt": {"name": "log"}}, attrs={"c": 0.013})
    assert sources.tray_name(nested) == "large_radius"
    assert sources.damping_c(nested) == 0.013       # the value used wins over the config's
    bare = _art(tmp_path / "design_x.h5", None)
    assert sources.tray_name(bare) == "design_x" and sources.damping_c(bare) is None


def test_run_name_skips_an_out_folder(tmp_path):
    (tmp_path / "reversing" / "out").mkdir(parents=True)
    art = _art(tmp_path / "reversing" / "out" / "track.h5", None, stage="track")
    assert sources.run_name(art) == "reversing"
    assert sources.find_key({"biped": {"r": 0.8, "bounds": {"r": 3}}}, "r") == 0.8


def test_time_must_increase(tmp_path):
    art = _art(tmp_path / "a.h5", None)
    art.data["time"] = np.array([0.0, 0.0, 1.0])
    with pytest.raises(InputError, match="a.h5: time: .*strictly increasing"):
        sources.finite_time(art)
    with pytest.raises(InputError, match="expected track"):
        sources.load(art, "track")


def test_tray_design_summarises_radius_and_rail_angle(tmp_path):
    def design(alpha, R=0.2):
        return sources.tray_design(_art(tmp_path / "d.h5", {"name": "x", "tray": {"R": R, "alpha": alpha}}))

    assert design({"value_deg": 30, "coefficients": None}) == r"R = 0.20 m, $\alpha$ = 30 deg"
    assert design({"value_deg": None, "coefficients": [0.0, float(np.deg2rad(60))]}, R=0.3) == \
        r"R = 0.30 m, $\alpha$ = 60 cos $\theta$ deg"
    assert design({"formula": "0.5+0.1*cos(theta)"}).endswith("= 0.5+0.1*cos(theta) rad")
