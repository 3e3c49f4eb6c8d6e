
import h5py
import numpy as np
import pytest

from coretray_cli.errors import InputError
from coretray_cli.io.artifacts import Dataset, file_sha256, read_artifact, write_artifact


def _write(path, **kw):
    return write_artifact(path, "demo", {
        "time": Dataset(np.linspace(0, 1, 5), "s"),
        "found": Dataset(np.array([True, False, True, True, True]), "1"),
        "kind": Dataset(np.array(["stop", "release"]), "text"),
        "group/x": Dataset(np.eye(2), "m"),
    }, attrs={"c": 0.02, "ok": True}, group_attrs={"group": {"TL": 0.3}},
        config="a: 1\n", **kw)


def test_roundtrip_keeps_data_units_and_provenance(tmp_path):
    src = tmp_path / "in.csv"
    src.write_text("t,phi\n0,0\n")
    out = _write(tmp_path / "a.h5", inputs=[src], command="coretray demo")
    art = read_artifact(out, "demo", required=["time", "group/x"])
    assert art.stage == "demo"
    np.testing.assert_allclose(art["time"], np.linspace(0, 1, 5))
    assert art["found"].dtype == bool and not art["found"][1]
    assert list(art["kind"]) == ["stop", "release"]
    assert art.units["group/x"] == "m"
    assert art.group_attrs["group"]["TL"] == 0.3
    assert art.attrs["command"] == "coretray demo"
    assert art.config == {"a": 1}
    assert art.inputs == [{"path": str(src), "sha256": file_sha256(src)}]
    for key in ("schema_version", "coretray_version", "created", "config_sha256"):
        assert key in art.attrs


def test_every_dataset_has_units(tmp_path):
    out = _write(tmp_path / "a.h5")
    with h5py.File(out) as h5:
        names = []
        h5.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
        assert names and all("units" in h5[n].attrs for n in names)


def test_wrong_stage_missing_dataset_and_truncation_are_refused(tmp_path):
    out = _write(tmp_path / "a.h5")
    with pytest.raises(InputError, match="'demo' artifact; expected track"):
        read_artifact(out, "track")
    with pytest.raises(InputError, match="theta.*missing|missing"):
        read_artifact(out, "demo", required=["theta"])
    raw = out.read_bytes()
    bad = tmp_path / "cut.h5"
    bad.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(InputError, match="cut.h5"):
        read_artifact(bad)
    with pytest.raises(InputError, match="file not found"):
        read_artifact(tmp_path / "none.h5")


def test_failed_write_leaves_previous_artifact_untouched(tmp_path):
    out = _write(tmp_path / "a.h5")
    before = out.read_bytes()
    with pytest.raises(TypeError):
        write_artifact(out, "demo", {"time": np.zeros(3)})  # not a Dataset
    assert out.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["a.h5"]


def test_reserved_attribute_is_refused(tmp_path):
    with pytest.raises(ValueError):
        write_artifact(tmp_path / "b.h5", "demo", {}, attrs={"stage": "x"})
    assert not (tmp_path / "b.h5").exists()
