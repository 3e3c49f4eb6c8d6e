import pytest
from pydantic import field_validator

from coretray_cli.config.base import StrictModel, load_config
from coretray_cli.errors import InputError


class Inner(StrictModel):
    radius: float

    @field_validator("radius")
    @classmethod
    def _positive(cls, v):
        if v <= 0:
            raise ValueError("must be > 0 m")
        return v


class Outer(StrictModel):
    name: str
    ball: Inner


def _load(tmp_path, text):
    p = tmp_path / "c.yaml"
    p.write_text(text)
    return p, lambda: load_config(p, Outer)


def test_valid_config_loads(tmp_path):
    _, load = _load(tmp_path, "name: a\nball: {radius: 0.05}\n")
    assert load().ball.radius == 0.05


@pytest.mark.parametrize("text, field, reason", [
    ("name: a\nball: {radius: 0.05, colour: red}\n", "ball.colour", "unknown key"),
    ("name: a\nball: {}\n", "ball.radius", "required key is missing"),
    ("name: a\nball: {radius: -1}\n", "ball.radius", "must be > 0 m"),
    ("name: a\nball: {radius: [1, 2}\n", "line 2", "malformed YAML"),
    ("", None, "config is empty"),
    ("- 1\n- 2\n", None, "expected a mapping"),
])
def test_bad_config_names_file_field_and_reason(tmp_path, text, field, reason):
    p, load = _load(tmp_path, text)
    with pytest.raises(InputError) as info:
        load()
    msg = info.value.message
    assert msg.startswith(str(p))
    assert reason in msg
    if field:
        assert field in msg


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="file not found"):
        load_config(tmp_path / "nope.yaml", Outer)
