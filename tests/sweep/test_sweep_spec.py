"""The sweep YAML: designs, task keys, and one clear line for every bad input."""

import pytest

from coretray_cli.errors import InputError
from coretray_cli.sweep import spec as spec_mod
from coretray_cli.sweep.spec import RangeAxis, load_sweep
from sweep_data import REPO, small_spec, write_spec

EXAMPLE = REPO / "configs/sweeps/example.yaml"


def test_the_example_has_four_designs_of_three_step_lengths():
    sw = load_sweep(EXAMPLE)
    designs = list(sw.designs())
    assert sw.n_designs == len(designs) == 4
    assert sw.tls == [0.1, 0.2, 0.3]
    assert [(d.axis_values["tray.R"], d.axis_values["tray.alpha.value_deg"]) for d in designs] == \
        [(0.15, 20.0), (0.15, 40.0), (0.2, 20.0), (0.2, 40.0)]
    assert len({d.key for d in designs}) == 4
    # each design's tray is the base tray with its axis values, validated
    d = designs[1]
    assert d.tray["tray"]["R"] == 0.15 and d.tray["tray"]["alpha"]["value_deg"] == 40.0
    assert d.tray["ball"]["mass"] == 1.1
    assert sw.pelvis == ["bisecting"]                        # the walker config's
    assert {d.step_time for d in designs} == {"cycle"}     # solve-gait's default
    assert sw.axis_units() == {"tray.R": "m", "tray.alpha.value_deg": "deg", "tilt": "text",
                               "pelvis": "text", "step_time": "text"}


def test_a_range_axis_includes_both_ends_without_rounding_noise():
    assert RangeAxis(start=20, stop=40, num=3).values() == [20.0, 30.0, 40.0]
    assert RangeAxis(start=0.1, stop=0.3, num=3).values() == [0.1, 0.2, 0.3]
    assert RangeAxis(start=0.5, stop=0.5, num=1).values() == [0.5]


def _keys(tmp_path, **changes):
    return [d.key for d in load_sweep(write_spec(tmp_path, small_spec(**changes))).designs()]


def test_task_keys_follow_inputs_version_and_solver_options(tmp_path, monkeypatch):
    base = _keys(tmp_path)
    assert base == _keys(tmp_path)                            # same inputs, same keys
    # the same sweep written differently (key order, a range for the same values)
    data = small_spec(axes={"tray.R": {"start": 0.18, "stop": 0.2, "num": 2}})
    assert [d.key for d in load_sweep(write_spec(tmp_path, dict(reversed(data.items())))).designs()] == base
    # a tray value, a solver option, the TL grid, a tilt: new keys for the designs they touch
    other = _keys(tmp_path, axes={"tray.R": [0.18, 0.21]})
    assert other[:2] == base[:2] and not set(other[2:]) & set(base)
    assert not set(_keys(tmp_path, gait=dict(small_spec()["gait"], intervals=18))) & set(base)
    assert not set(_keys(tmp_path, tl=[0.25, 0.3, 0.35])) & set(base)
    monkeypatch.setattr(spec_mod, "__version__", "99.0")
    assert not set(_keys(tmp_path)) & set(base)


def test_the_gait_objectives_are_those_of_solve_gait():
    from coretray_cli.coupled.problem import OBJECTIVES as COUPLED
    from coretray_cli.gait.problem import OBJECTIVES
    assert tuple(spec_mod.OBJECTIVES) == tuple(OBJECTIVES)
    field = spec_mod.GaitOptions.model_fields["objective"]
    assert set(field.annotation.__args__) == set(OBJECTIVES) | set(COUPLED)


@pytest.mark.parametrize("change, field, words", [
    ({"colour": "red"}, "colour", "unknown key"),
    ({"axes": {"tray.Rr": [0.1]}}, "axes.tray.Rr", "the tray schema has no key 'Rr' under tray"),
    ({"axes": {"tray.R.x": [0.1]}}, "axes.tray.R.x", "tray.R is a value"),
    ({"axes": {"tray.R": []}}, "axes.tray.R", "empty axis"),
    ({"axes": {"tray.R": [0.1, 0.1]}}, "axes.tray.R", "repeated value"),
    ({"axes": {"tray.R": [0.2, -0.1]}}, "axes", "tray.R = -0.1 is not a valid tray: tray.R: R must be > 0 m"),
    ({"tl": []}, "tl", "empty axis"),
    ({"tl": [0.3, -0.1]}, "tl", "> 0 m"),
    ({"tilt": []}, "tilt", "empty axis"),
    ({"tilt": [{"pump": {"ratio": 2, "amplitude_deg": 5, "offset_deg": -10}, "log": "x.csv"}]},
     "tilt[0]", "exactly one of pump, profile, log"),
    ({"tilt": [{"pump": {"ratio": 2, "amplitude_deg": 5, "offset_deg": 3}}]}, "tilt[0].pump.offset_deg",
     "less than 0"),
    ({"gait": {"pelvis": ["upright"]}}, "gait.pelvis[0]", "'level', 'bisecting' or 'torso'"),
    ({"gait": {"pelvis": []}}, "gait.pelvis", "empty axis"),
    ({"gait": {"step_time": [-1.0]}}, "gait.step_time", "> 0 s"),
    ({"gait": {"step_time": [12.0]}}, "gait.step_time", "outside the walker's step_time bounds"),
    ({"gait": {"phase": 1.5}}, "gait.phase", "[0, 1)"),
    ({"chain": "coupled"}, "tilt", "the coupled chain takes no tilt axis"),
])
def test_bad_sweep_yaml_is_refused_in_one_line(tmp_path, change, field, words):
    data = small_spec(**change)
    path = write_spec(tmp_path, data)
    with pytest.raises(InputError) as exc:
        list(load_sweep(path).designs())
    msg = exc.value.message
    assert exc.value.exit_code == 2 and "\n" not in msg
    assert str(path) in msg and field in msg and words in msg, msg


def test_missing_files_and_a_start_a_pump_lacks(tmp_path):
    data = small_spec(tilt=[{"profile": "nowhere.yaml"}])
    with pytest.raises(InputError, match="nowhere.yaml: tilt\\[0\\].profile: file not found"):
        load_sweep(write_spec(tmp_path, data))
    data = small_spec(simulate={"duration": 10})
    with pytest.raises(InputError, match="pump tilt needs the ball's start"):
        load_sweep(write_spec(tmp_path, data))
    (tmp_path / "tilt.csv").write_text("t,phi\n0,0\n1,0\n2,0\n")
    data = small_spec(simulate={"duration": 10}, tilt=[{"log": "tilt.csv"}])
    with pytest.raises(InputError, match="CSV tilt log has no ball angle"):
        load_sweep(write_spec(tmp_path, data))
    data = small_spec(tray="no_tray.yaml")
    with pytest.raises(InputError, match="no_tray.yaml: file not found"):
        load_sweep(write_spec(tmp_path, data))


def test_relative_paths_are_relative_to_the_sweep_file(tmp_path):
    sw = load_sweep(EXAMPLE)
    assert sw.base_tray["name"] == "hardware"
    data = small_spec(tilt=[{"profile": str(REPO / "configs/tilt/end_to_end.yaml")}])
    sw = load_sweep(write_spec(tmp_path, data))
    assert sw.tilts[0].label == "end_to_end" and len(sw.tilts[0].spec["sha256"]) == 64


def test_a_moved_tilt_file_keeps_the_keys_and_repeated_designs_are_refused(tmp_path):
    from coretray_cli.sweep.execute import plan_sweep

    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    for sub in ("a", "b"):
        (tmp_path / sub / "tilt.csv").write_text("t,phi\n0,-0.2\n1,-0.2\n2,-0.2\n")
    keys = []
    for sub in ("a", "b"):
        data = small_spec(tilt=[{"log": str(tmp_path / sub / "tilt.csv")}])
        keys.append([d.key for d in load_sweep(write_spec(tmp_path / sub, data)).designs()])
    assert keys[0] == keys[1]
    # 30 and 30.0 deg are one rail angle: the two designs would be one task
    data = small_spec(axes={"tray.alpha.value_deg": [30, 30.0]})
    with pytest.raises(InputError, match="two designs have the same inputs"):
        plan_sweep(load_sweep(write_spec(tmp_path, data)), tmp_path / "out")


def _numeric_tray_keys(model=None, prefix=""):
    """Every numeric leaf key of the tray schema (dotted), as a sweep axis names it."""
    import typing

    from coretray_cli.config.tray import TrayConfig
    model = model or TrayConfig
    for name, info in model.model_fields.items():
        sub = spec_mod._model_of(info.annotation)
        if sub is not None:
            yield from _numeric_tray_keys(sub, prefix + name + ".")
            continue
        kinds = set(typing.get_args(info.annotation) or (info.annotation,))
        for k in list(kinds):
            kinds |= set(typing.get_args(k))
        if float in kinds or int in kinds:
            yield prefix + name


def test_every_numeric_tray_key_states_its_unit():
    """A swept key's Parquet unit comes from its description's last comma-separated part: every numeric key
    states one there (1 for a ratio), and the motor's are these."""
    from coretray_cli.config.tray import TrayConfig
    keys = list(_numeric_tray_keys())
    assert "motor.winding_resistance" in keys and "mount_offset" in keys and "ball.mass" in keys
    for key in keys:
        desc = (spec_mod.schema_field(TrayConfig, key).description or "").split(";")[0]
        tail = desc.rsplit(",", 1)[-1].strip()
        assert spec_mod.field_units(TrayConfig, key) == tail, key
    units = {k: spec_mod.field_units(TrayConfig, k) for k in keys}
    assert {k: v for k, v in units.items() if k.startswith("motor.")} == {
        "motor.gear_ratio": "1", "motor.rated_torque": "N m", "motor.peak_torque": "N m",
        "motor.no_load_speed": "rad/s", "motor.torque_constant": "N m/A", "motor.winding_resistance": "Ohm",
        "motor.rotor_inertia": "kg m^2"}
    assert units["mount_offset"] == "m" and units["ball.mass"] == "kg" and units["damping.c"] == "N m s/rad"
