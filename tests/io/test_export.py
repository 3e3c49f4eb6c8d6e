import csv
import json

import numpy as np
from scipy.io import loadmat

from coretray_cli.cli import main
from coretray_cli.io.artifacts import Dataset, read_artifact, write_artifact
from coretray_cli.io.export import export_csv, export_mat


def _artifact(tmp_path):
    t = np.linspace(0.0, 1.0, 4)
    return write_artifact(tmp_path / "a.h5", "track", {
        "time": Dataset(t, "s"),
        "theta": Dataset(np.array([0.1, np.nan, 0.3, 0.4]), "rad"),
        "ball_position": Dataset(np.arange(12.0).reshape(4, 3), "m"),
        "found": Dataset(np.array([1, 0, 1, 1], bool), "1"),
        "c": Dataset(0.01, "N m s/rad"),
        "events/time": Dataset(np.array([0.2, 0.7]), "s"),
    }, attrs={"fraction_found": 0.75}, config="name: demo\n", command="coretray track v.mp4")


def test_csv_tables_carry_values_and_units(tmp_path):
    art = read_artifact(_artifact(tmp_path))
    files = export_csv(art, tmp_path / "csv")
    names = sorted(f.name for f in files)
    assert names == ["data.csv", "events.csv", "metadata.json"]
    rows = list(csv.reader(open(tmp_path / "csv" / "data.csv")))
    header = rows[0]
    assert "theta [rad]" in header and "ball_position_z [m]" in header and "time [s]" in header
    z = [float(r[header.index("ball_position_z [m]")]) for r in rows[1:]]
    assert z == [2.0, 5.0, 8.0, 11.0]
    assert rows[2][header.index("theta [rad]")] == ""  # NaN stays missing, never filled
    meta = json.loads((tmp_path / "csv" / "metadata.json").read_text())
    assert meta["datasets"]["c"] == {"value": 0.01, "units": "N m s/rad"}
    assert meta["attrs"]["command"] == "coretray track v.mp4"


def test_mat_file_opens_with_groups_as_structs(tmp_path):
    art = read_artifact(_artifact(tmp_path))
    out = export_mat(art, tmp_path / "a.mat")
    mat = loadmat(out, squeeze_me=True)
    np.testing.assert_allclose(mat["ball_position"], np.arange(12.0).reshape(4, 3))
    np.testing.assert_allclose(mat["events"]["time"].item(), [0.2, 0.7])
    assert mat["units"]["theta"].item() == "rad"


def test_export_command(tmp_path, capsys):
    src = _artifact(tmp_path)
    try:
        main(["export", str(src), "-o", str(tmp_path / "out"), "--format", "csv"])
    except SystemExit as exc:
        assert exc.code in (0, None)
    assert (tmp_path / "out" / "data.csv").exists()
