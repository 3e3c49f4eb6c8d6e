"""Benchmark of the coupled walker: the TL sweep of `solve-gait --tray` and the design table of `coretray design`.

    python benchmarks/bench_coupled.py [--out /tmp/coretray_bench_coupled] [--quick]

Runs the commands as a user would (subprocesses, wall-clock seconds) on the bundled hardware
tray (configs/trays/hardware.yaml) and the paper's walker (configs/biped/paper.yaml, bisecting
pelvis):

1. ``solve-gait --tray ... --tl 0.05:0.45:0.05`` (default mesh and refinement), beside the
   same sweep of the walker with the ball locked at the hip (``--ps none`` with ``M_t`` the
   ball's 1.1 kg at mount offset 0: the same layer, no tray) as the baseline of the time ratio;
2. ``design --tl 0.1,0.2,0.3,0.4 --step-time 0.9,1.2`` (one tray per row);
3. ``design --hip-torque none --tl 0.2,0.3`` (passive legs, the tray the only actuator).

Prints each command's time, the sweep's summary and the design tables. ``--quick`` runs a
coarse version (fewer rows, N = 16) to check the script.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np

REPO = Path(__file__).resolve().parents[1]
CT = [sys.executable, "-m", "coretray_cli"]
TRAY = REPO / "configs/trays/hardware.yaml"


def run(args: list[str], log: Path) -> float:
    t0 = time.perf_counter()
    with open(log, "w") as fh:
        code = subprocess.call(CT + args, stdout=fh, stderr=subprocess.STDOUT, cwd=REPO)
    elapsed = time.perf_counter() - t0
    print(f"  {' '.join(args[:1] + args[1:6])} ... -> exit {code}, {elapsed:.0f} s (log {log})", flush=True)
    return elapsed


def sweep_table(path: Path) -> None:
    with h5py.File(path) as f:
        s = {k: f["summary"][k][()] for k in f["summary"]}
    print(f"  {'TL':>5} {'valid':>5} {'t_f':>6} {'hip max':>8} {'tau RMS':>8} {'P_el':>6} {'elastic':>8}")
    for i in range(len(s["TL"])):
        print(f"  {s['TL'][i]:5.2f} {int(s['valid'][i]):5d} {s['t_f'][i]:6.3f} {s['peak_hip_torque'][i]:8.3f} "
              f"{s['rms_tilt_torque'][i]:8.3f} {s['mean_electrical_power'][i]:6.2f} {s['elastic_value'][i]:8.3g}")


def design_table(path: Path) -> None:
    with h5py.File(path) as f:
        t = {k: f["table"][k][()] for k in f["table"]}
    cols = ("TL", "t_f", "valid", "R", "mount", "alpha_min_deg", "alpha_max_deg", "hip_effort", "template_hip_effort",
            "locked_hip_effort", "ratio_to_locked", "theta_min_deg", "theta_max_deg", "tilt_work", "rms_tilt_torque",
            "resolve_agrees", "hip_torque_needed")
    print("  " + " ".join(f"{c[:9]:>9}" for c in cols))
    for i in range(len(t["TL"])):
        print("  " + " ".join(f"{float(t[c][i]):9.4g}" for c in cols))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("/tmp/coretray_bench_coupled"))
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args(argv)
    out = a.out
    out.mkdir(parents=True, exist_ok=True)
    tls = "0.2:0.4:0.1" if a.quick else "0.05:0.45:0.05"
    mesh = ["--intervals", "16"] if a.quick else []
    print("1. coupled TL sweep against the walker with the ball locked at the hip (same layer, no tray)")
    t_c = run(["solve-gait", "--tray", str(TRAY), "--tl", tls, "-o", str(out / "coupled_sweep.h5")] + mesh,
              out / "coupled_sweep.log")
    import yaml
    biped = yaml.safe_load((REPO / "configs/biped/paper.yaml").read_text())
    biped.update(M_t=yaml.safe_load(TRAY.read_text())["ball"]["mass"], mount_offset=0.0,
                 name="paper-ball-at-hip")
    locked = out / "biped_ball_at_hip.yaml"
    locked.write_text(yaml.safe_dump(biped, sort_keys=False))
    t_w = run(["solve-gait", "--ps", "none", "--biped", str(locked), "--tl", tls,
               "-o", str(out / "compass_sweep.h5")] + mesh, out / "compass_sweep.log")
    print(f"  coupled {t_c:.0f} s, ball locked at the hip {t_w:.0f} s: ratio {t_c / t_w:.2f}")
    sweep_table(out / "coupled_sweep.h5")
    print("2. design table")
    rows = ["--tl", "0.3", "--step-time", "0.9"] if a.quick else ["--tl", "0.1,0.2,0.3,0.4", "--step-time", "0.9,1.2"]
    t_d = run(["design", "--tray", str(TRAY), "-o", str(out / "design_table")] + rows + mesh, out / "design.log")
    print(f"  {t_d:.0f} s")
    design_table(out / "design_table" / "design.h5")
    print("3. design with passive legs")
    t_n = run(["design", "--tray", str(TRAY), "--hip-torque", "none", "--tl", "0.3" if a.quick else "0.2,0.3",
               "-o", str(out / "design_none")] + mesh, out / "design_none.log")
    print(f"  {t_n:.0f} s")
    design_table(out / "design_none" / "design.h5")
    return 0


if __name__ == "__main__":
    sys.exit(main())
