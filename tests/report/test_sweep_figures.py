"""report --sweep: the design map and the best designs per TL from a sweep table."""

import math

import numpy as np
import pandas as pd
import pytest

from coretray_cli.cli import main
from coretray_cli.report.sweep_figures import _cell, best_designs, make_sweep_report, varying_axes
from coretray_cli.sweep.results import build_table, write_table

AXES = ["tray.R", "tray.alpha.value_deg", "tilt", "pelvis", "step_time"]
UNITS = {"tray.R": "m", "tray.alpha.value_deg": "deg", "tilt": "text", "pelvis": "text",
         "step_time": "text"}


def _row(i, R, alpha, tl, status="ok", valid=True, feasible=True, t_f=2.0, objective=None, dev=math.nan):
    return {"design": f"d{i:015d}", "design_index": i, "tray.R": R, "tray.alpha.value_deg": alpha,
            "tilt": "pump", "pelvis": "level", "step_time": "free", "TL": tl, "status": status,
            "failure": "" if status == "ok" else "design", "stage": "" if status == "ok" else "fit-ps",
            "error": "" if status == "ok" else "no PS", "feasible": feasible and status == "ok",
            "valid": valid and status == "ok", "t_f": t_f if status == "ok" else None,
            "objective": (t_f if objective is None else objective) if status == "ok" else None,
            "ps_deviation_needed": dev, "iterations": 10, "n_intervals": 16,
            "peak_u1": 3.0 * t_f if status == "ok" else None, "objective_name": "fastest"}


@pytest.fixture
def sweep_dir(tmp_path):
    rows = [
        _row(0, 0.15, 20.0, 0.1, t_f=2.0), _row(0, 0.15, 20.0, 0.3, t_f=1.7),
        _row(1, 0.15, 40.0, 0.1, t_f=1.9), _row(1, 0.15, 40.0, 0.3, feasible=False, valid=False,
                                                 t_f=5.0, dev=0.041),
        _row(2, 0.20, 20.0, 0.1, status="failed"), _row(2, 0.20, 20.0, 0.3, status="failed"),
        _row(3, 0.20, 40.0, 0.1, t_f=2.6), _row(3, 0.20, 40.0, 0.3, valid=False, t_f=1.2),
    ]
    meta = {"name": "t", "design_axes": AXES, "n_designs": 4, "n_ok": 3, "n_failed": 1,
            "complete": True, "objective": "fastest", "intervals": 16}
    write_table(tmp_path / "sweep.parquet", build_table(rows, UNITS, meta))
    return tmp_path


def test_the_best_design_per_tl_is_the_valid_one_of_lowest_objective(sweep_dir):
    df = pd.read_parquet(sweep_dir / "sweep.parquet")
    assert varying_axes(df, AXES) == ["tray.R", "tray.alpha.value_deg"]
    best = best_designs(df, AXES)
    # TL 0.1: d1 (1.9 s) before d0 (2.0) and d3 (2.6); d2 failed
    assert list(best[best["TL"] == 0.1]["design"]) == ["d000000000000001", "d000000000000000",
                                                        "d000000000000003"]
    # TL 0.3: d3's faster gait fails the checks and d1 has none: only d0
    top = best[best["TL"] == 0.3]
    assert list(top["design"]) == ["d000000000000000"] and list(top["rank"]) == [1]


def test_cells_say_why_a_design_has_no_gait(sweep_dir):
    df = pd.read_parquet(sweep_dir / "sweep.parquet")
    texts = {(r["design"], r["TL"]): _cell(r)[2] for _, r in df.iterrows()}
    assert texts[("d000000000000001", 0.3)] == "no gait\n4.1 cm"
    assert texts[("d000000000000002", 0.1)] == "failed\n(fit-ps)"
    assert texts[("d000000000000003", 0.3)] == "invalid"
    assert texts[("d000000000000000", 0.3)] == "5.1 N m\n1.70 s"
    assert np.isnan(_cell(df.iloc[2 * 2])[0])


def test_report_sweep_writes_the_maps_and_the_best_designs(sweep_dir, tmp_path, capsys):
    figs = tmp_path / "figs"
    with pytest.raises(SystemExit) as exc:
        main(["report", "-o", str(figs), "--sweep", str(sweep_dir)])
    out = capsys.readouterr().out
    assert (exc.value.code or 0) == 0
    for name in ("sweep_design_map.png", "sweep_feasibility.png", "sweep_best.csv"):
        assert (figs / name).stat().st_size > 1000 or name.endswith(".csv")
    assert "TL = 0.3 m: best design d000000000000000 (tray.R = 0.15, tray.alpha.value_deg = 20)" in out
    best = pd.read_csv(figs / "sweep_best.csv")
    assert list(best.columns[:4]) == ["TL [m]", "rank", "design", "tray.R [m]"]
    assert len(best) == 4
    files, notes, lines = make_sweep_report(sweep_dir / "sweep.parquet", tmp_path / "again")
    assert len(files) == 3 and not notes and len(lines) == 2
