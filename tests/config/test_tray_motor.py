"""The tray config's optional tilt motor and mount: values, and refusals naming the key."""

from __future__ import annotations

import math

import pytest
import yaml

from coretray_cli.config.biped import BipedConfig
from coretray_cli.config.tray import load_tray
from coretray_cli.errors import InputError
from tray_data import base_tray

OZ_IN = 0.00706155183          # N m per oz-in
MOTOR = {"name": "m", "gear_ratio": 264, "rated_torque": 0.014123, "peak_torque": 0.042369,
         "no_load_speed": 1340.4, "torque_constant": 0.01603, "winding_resistance": 4.63,
         "rotor_inertia": 2.3303e-7}


def _load(tmp_path, **top):
    path = tmp_path / "tray.yaml"
    path.write_text(yaml.safe_dump(base_tray(**top)))
    return path, load_tray(path)


def test_hardware_motor_is_the_datasheet_in_si(repo):
    m = load_tray(repo / "configs/trays/hardware.yaml").motor
    assert m.gear_ratio == 264
    assert m.rated_torque == pytest.approx(2.0 * OZ_IN, rel=1e-4)
    assert m.peak_torque == pytest.approx(6.0 * OZ_IN, rel=1e-4)
    assert m.no_load_speed == pytest.approx(12800 * 2 * math.pi / 60, rel=1e-4)
    assert m.torque_constant == pytest.approx(2.27 * OZ_IN, rel=1e-4)
    assert m.rotor_inertia == pytest.approx(3.3e-5 * OZ_IN, rel=1e-4)
    # the back-EMF at no-load speed is close to the rated 24 V (no-load current aside)
    assert 20.0 < m.torque_constant * m.no_load_speed <= 24.0


def test_motor_and_mount_are_optional(tmp_path):
    _, cfg = _load(tmp_path)
    assert cfg.motor is None and cfg.mount_offset is None
    _, cfg = _load(tmp_path, motor=MOTOR, mount_offset=0.15)
    assert cfg.motor.rotor_inertia == 2.3303e-7 and cfg.mount_offset == 0.15
    assert BipedConfig(M_t=1.0, m=0.5, r=1.0, a=0.5).pelvis_mass == 0.0


@pytest.mark.parametrize("edit, field, words", [
    ({"rated_torque": None}, "motor.rated_torque", "missing"),
    ({"torque_constant": None}, "motor.torque_constant", "missing"),
    ({"rotor_inertia": 0.0}, "motor.rotor_inertia", "> 0"),
    ({"winding_resistance": -1.0}, "motor.winding_resistance", "> 0"),
    ({"no_load_speed": float("inf")}, "motor.no_load_speed", "> 0"),
    ({"peak_torque": 0.01}, "motor", "below rated_torque"),
    ({"gear_ratio": 100}, "motor", "differs from hall.gear_ratio"),
    ({"poles": 4}, "motor.poles", "unknown key"),
])
def test_bad_motor_is_refused_with_the_key(tmp_path, edit, field, words):
    motor = dict(MOTOR)
    for key, value in edit.items():
        if value is None:
            del motor[key]
        else:
            motor[key] = value
    path = tmp_path / "tray.yaml"
    path.write_text(yaml.safe_dump(base_tray(motor=motor)))
    with pytest.raises(InputError) as err:
        load_tray(path)
    assert err.value.field == field, err.value.message
    assert words in err.value.reason and err.value.exit_code == 2


def test_bad_mount_and_pelvis_mass_are_refused(tmp_path):
    path = tmp_path / "tray.yaml"
    path.write_text(yaml.safe_dump(base_tray()) + "mount_offset: .nan\n")
    with pytest.raises(InputError, match="mount_offset"):
        load_tray(path)
    with pytest.raises(Exception, match="pelvis_mass"):
        BipedConfig(M_t=1.0, m=0.5, r=1.0, a=0.5, pelvis_mass=-0.1)
