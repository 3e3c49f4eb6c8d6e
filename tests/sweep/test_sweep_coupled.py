"""The coupled chain: each design's tray on the coupled walker (solve-gait --tray), no
simulate-tray or fit-ps; its rows, artifacts and units, and the keys it refuses."""

import copy
import math

import numpy as np
import pytest

from coretray_cli.cli import main
from coretray_cli.errors import InputError
from coretray_cli.io.artifacts import read_artifact
from coretray_cli.sweep import execute
from coretray_cli.sweep.gaits import coupled_columns
from coretray_cli.sweep.results import read_table, write_manifest
from coretray_cli.sweep.spec import load_sweep
from sweep_data import REPO, small_spec, write_spec

#: The hardware tray's tilt motor (N m at the shaft) and one rated at 0.3 times it, whose
#: RMS torque cannot hold the ball through a 0.9 s step: no checked gait, an elastic answer.
RATED = 0.014123
WEAK_RATED = 0.0042369

#: 2 motors x 2 TL on a coarse mesh (8 intervals, no refinement, no second pass).
COUPLED = {
    "name": "coupled",
    "chain": "coupled",
    "tray": str(REPO / "configs/trays/hardware.yaml"),
    "biped": str(REPO / "configs/biped/paper.yaml"),
    "axes": {"motor.rated_torque": [RATED, WEAK_RATED]},
    "tl": [0.25, 0.3],
    "gait": {"step_time": [0.9], "objective": "effort", "intervals": 8, "defect_tol": 0,
             "second_pass": False},
}


def coupled_spec(**changes) -> dict:
    """A deep copy of :data:`COUPLED` with top-level keys replaced."""
    data = copy.deepcopy(COUPLED)
    data.update(changes)
    return data


def _run(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main([str(a) for a in argv])
    out = capsys.readouterr()
    return exc.value.code or 0, out.out, out.err


def test_a_coupled_spec_with_a_tilt_axis_is_refused_in_one_line(tmp_path, capsys):
    data = coupled_spec(tilt=small_spec()["tilt"])
    path = write_spec(tmp_path, data)
    code, _, err = _run(["sweep", path, "-o", tmp_path / "r"], capsys)
    assert code == 2 and err.count("\n") == 1
    assert "tilt: the coupled chain takes no tilt axis" in err and "remove the tilt key" in err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("changes, where, reason", [
    ({"simulate": {"duration": 10}}, "simulate", "no simulate-tray or fit-ps stage"),
    ({"gait": {"phase": 0.0}}, "gait.phase", "does not apply to the coupled chain"),
    ({"gait": {"step_time": ["cycle"]}}, "gait.step_time", "no cycle of its own"),
    ({"gait": {"impact": "locked_rail"}}, "gait.impact", "locked_tilt and free_tilt"),
])
def test_keys_the_coupled_chain_does_not_use_are_refused(tmp_path, changes, where, reason):
    with pytest.raises(InputError, match=f"{where}: .*{reason}"):
        load_sweep(write_spec(tmp_path, coupled_spec(**changes)))


def test_the_coupled_walker_needs_the_trays_motor_and_the_decoupled_chain_refuses_its_options(
        tmp_path):
    import yaml

    tray = yaml.safe_load((REPO / "configs/trays/hardware.yaml").read_text())
    tray.pop("motor")
    (tmp_path / "tray.yaml").write_text(yaml.safe_dump(tray))
    with pytest.raises(InputError, match="tray.yaml: motor: the coupled walker needs the tilt motor"):
        load_sweep(write_spec(tmp_path, coupled_spec(tray=str(tmp_path / "tray.yaml"))))
    for gait, where in (({"hip_torque": "none"}, "gait.hip_torque"),
                        ({"objective": "electrical"}, "gait.objective"),
                        ({"impact": "free_tilt"}, "gait.impact")):
        with pytest.raises(InputError, match=where):
            load_sweep(write_spec(tmp_path, small_spec(gait=gait)))
    with pytest.raises(InputError, match="tilt: the decoupled chain pumps each tray"):
        data = small_spec()
        data.pop("tilt")
        load_sweep(write_spec(tmp_path, data))


def test_coupled_designs_have_no_tilt_axis_and_keys_of_their_own(tmp_path):
    sw = load_sweep(write_spec(tmp_path, coupled_spec(gait={})))
    designs = list(sw.designs())
    assert sw.n_designs == len(designs) == 2
    assert sw.design_axes == ["motor.rated_torque", "pelvis", "step_time"]
    assert sw.axis_units()["motor.rated_torque"] == "N m"
    assert [d.step_time for d in designs] == ["free", "free"]     # solve-gait --tray's default
    assert all(d.tilt is None and "tilt" not in d.axis_values for d in designs)
    assert "simulate" not in sw.shared and "phase" not in sw.shared["gait"]
    # the same tray in the decoupled chain is another task
    decoupled = load_sweep(write_spec(tmp_path, small_spec(axes={}, tilt=small_spec()["tilt"][:1]),
                                      name="d.yaml"))
    assert "hip_torque" not in decoupled.shared["gait"]
    assert not {d.key for d in designs} & {d.key for d in decoupled.designs()}
    # the chain's own options enter its keys
    other = load_sweep(write_spec(tmp_path, coupled_spec(gait={"hip_torque": "none"}), name="o.yaml"))
    assert not {d.key for d in designs} & {d.key for d in other.designs()}


@pytest.mark.slow
def test_a_tiny_coupled_sweep_on_a_local_cluster(tmp_path):
    sw = load_sweep(write_spec(tmp_path, coupled_spec()))
    out = tmp_path / "out"
    plan = execute.plan_sweep(sw, out)
    conn = execute.connect(None, 1, dashboard_address=":0")
    try:
        write_manifest(out, sw, "test")
        outcome = execute.run_sweep(sw, out, plan, conn, command="coretray sweep test")
    finally:
        conn.close()
    assert outcome.n_ok == 2 and outcome.n_failed == 0
    df, units, meta = read_table(out)
    assert meta["chain"] == "coupled" and meta["complete"]
    # one complete row per (design, TL): every coupled column, with its units
    assert len(df) == 4 and sorted(df["TL"]) == [0.25, 0.25, 0.3, 0.3]
    for name, (unit, _) in coupled_columns().items():
        assert units[name] == unit, name
    assert units["t_f"] == "s" and units["peak_tilt_torque"] == "N m" and units["motor.rated_torque"] == "N m"
    assert "tilt" not in df.columns and "ps_min" not in df.columns
    assert (df["status"] == "ok").all()
    for col in ("t_f", "peak_hip_torque", "peak_tilt_torque", "rms_tilt_torque", "theta_min", "min_FN"):
        assert np.isfinite(df[col]).all(), col
    # each row is a checked gait or has an elastic answer; the weak motor's are elastic
    assert df["answered"].all()
    for _, r in df.iterrows():
        assert r["valid"] or (r["elastic_quantity"] == "tilt_motor_factor_needed"
                              and math.isfinite(r["elastic_value"]))
    strong = df[df["motor.rated_torque"] == RATED]
    weak = df[df["motor.rated_torque"] == WEAK_RATED]
    assert strong["valid"].all() and strong["motor_within_limits"].all()
    assert not weak["valid"].any() and (weak["elastic_value"] > 1.0).all()
    assert np.allclose(df["t_f"], 0.9)                 # the step time given
    # the stage artifact sits in the design's folder, its summary the rows'
    for d in sw.designs():
        folder = out / "designs" / d.folder_name
        art = read_artifact(folder / "gait.h5", "solve-gait")
        assert art.attrs["coupled"] and art.attrs["n_intervals"] == 8
        assert not (folder / "sim.h5").exists() and not (folder / "ps.h5").exists()
        rows = df[df["design"] == d.folder_name].sort_values("TL")
        np.testing.assert_array_equal(rows["t_f"], art["summary/t_f"])
        np.testing.assert_array_equal(rows["valid"], art["summary/valid"])


def test_the_sweep_report_refuses_a_coupled_table_in_one_line(tmp_path, capsys):
    from coretray_cli.sweep.results import build_table, write_table

    write_table(tmp_path / "sweep.parquet",
                build_table([], {}, {"name": "coupled", "chain": "coupled"}, chain="coupled"))
    code, _, err = _run(["report", "-o", tmp_path / "figs", "--sweep", tmp_path], capsys)
    assert code == 2 and err.count("\n") == 1 and "a coupled sweep's table" in err
