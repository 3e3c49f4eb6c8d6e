"""Benchmark of `coretray sweep`: 2 workers against 1, and the cost of a Dask task.

    python benchmarks/bench_sweep.py [--sweep configs/sweeps/example.yaml]

Three runs of the same sweep, each in a fresh process and a fresh output folder:

* ``direct``: every design's chain called one after the other in one process
  (:func:`coretray_cli.sweep.execute.direct`, no Dask), with the workers' one-thread
  BLAS and OpenMP settings: the baseline;
* ``1 worker`` and ``2 workers``: ``coretray sweep --workers N`` on a LocalCluster.

Printed: wall time of each command, the time of the sweep itself (tasks submitted to
table written), the speed-up of 2 workers over 1 (target >= 1.6x on 2 cores), and the
per-task overhead of Dask: the 1-worker sweep's time against the direct chains' time,
per task and in % of a task (target < 5 %), split into dispatch (sweep time minus the
tasks' own time in the worker) and the chain running slower inside a worker. The rows of
the three runs are compared (they must be identical). The load average before each run
is printed: other processes on the machine slow the runs down, and the speed-up needs
two idle cores.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

DIRECT = """
import json, sys, time
from pathlib import Path
from coretray_cli.sweep.spec import load_sweep
from coretray_cli.sweep import execute
sw = load_sweep(sys.argv[1])
t0 = time.perf_counter()
records = execute.direct(sw, Path(sys.argv[2]))
elapsed = time.perf_counter() - t0
from coretray_cli.sweep.results import build_table, design_rows, write_table
rows = [r for d in sw.designs() for r in design_rows(d, records[d.key], sw.tls)]
write_table(Path(sys.argv[2]) / "sweep.parquet", build_table(rows, sw.axis_units(), {"name": sw.name}))
print(json.dumps({"elapsed": elapsed, "tasks": [r["task_time_s"] for r in records.values()],
                  "cpu": [r["task_cpu_s"] for r in records.values()]}))
"""


def _load() -> str:
    return "{:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def _coretray() -> list[str]:
    exe = Path(sys.executable).with_name("coretray")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "coretray_cli"]


def run_direct(sweep: Path, out: Path) -> dict:
    from coretray_cli.sweep.execute import WORKER_ENV

    # the workers' single-threaded BLAS and OpenMP: with two OpenBLAS threads the sums in
    # Ipopt's linear algebra round differently, and a few solves take another path
    env = dict(os.environ, **WORKER_ENV)
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-c", DIRECT, str(sweep), str(out)], capture_output=True,
                         text=True, cwd=REPO, env=env)
    wall = time.perf_counter() - t0
    if res.returncode:
        raise SystemExit(res.stderr)
    data = json.loads(res.stdout.strip().splitlines()[-1])
    return {"wall": wall, "sweep": data["elapsed"], "tasks": data["tasks"], "cpu": data["cpu"]}


def run_sweep(sweep: Path, out: Path, workers: int) -> dict:
    t0 = time.perf_counter()
    res = subprocess.run(_coretray() + ["sweep", str(sweep), "-o", str(out), "--workers", str(workers)],
                         capture_output=True, text=True, cwd=REPO)
    wall = time.perf_counter() - t0
    if res.returncode:
        raise SystemExit(res.stderr)
    m = re.search(r"from an earlier run\) in ([0-9.]+) s", res.stdout)
    import pandas as pd
    df = pd.read_parquet(out / "sweep.parquet")
    first = df.drop_duplicates("design")
    return {"wall": wall, "sweep": float(m.group(1)), "tasks": first["task_time_s"].tolist(),
            "cpu": first["task_cpu_s"].tolist()}


def _rows(out: Path):
    import pandas as pd
    from coretray_cli.sweep.results import TIMING_COLUMNS
    df = pd.read_parquet(out / "sweep.parquet")
    return df[[c for c in df.columns if c not in TIMING_COLUMNS and c in
               ("design", "TL", "status", "t_f", "objective", "iterations", "feasible", "valid")]]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweep", type=Path, default=REPO / "configs/sweeps/example.yaml")
    ap.add_argument("--keep", type=Path, default=None, help="keep the outputs in this folder")
    args = ap.parse_args(argv)
    base = Path(tempfile.mkdtemp(prefix="bench_sweep_")) if args.keep is None else args.keep
    print(f"sweep {args.sweep}, {os.cpu_count()} cores; outputs in {base}")
    runs = {}
    for name, fn in (("2 workers", lambda o: run_sweep(args.sweep, o, 2)),
                     ("1 worker", lambda o: run_sweep(args.sweep, o, 1)),
                     ("direct", lambda o: run_direct(args.sweep, o))):
        out = base / name.replace(" ", "_")
        shutil.rmtree(out, ignore_errors=True)
        load = _load()
        runs[name] = fn(out)
        runs[name]["load"] = load
        runs[name]["out"] = out
        r = runs[name]
        print(f"  {name:9s}: wall {r['wall']:6.1f} s, sweep {r['sweep']:6.1f} s, tasks "
              f"{sum(r['tasks']):6.1f} s in all ({len(r['tasks'])}, CPU {sum(r['cpu']):6.1f} s), "
              f"load before {load}", flush=True)
    d, one, two = runs["direct"], runs["1 worker"], runs["2 workers"]
    n = len(d["tasks"])
    import pandas as pd
    same = all(_rows(runs[k]["out"]).equals(_rows(d["out"])) for k in ("1 worker", "2 workers"))
    speedup = one["sweep"] / two["sweep"]
    speedup_wall = one["wall"] / two["wall"]
    per_task = (one["sweep"] - d["sweep"]) / n
    dispatch = (one["sweep"] - sum(one["tasks"])) / n
    slower = (sum(one["tasks"]) - sum(d["tasks"])) / n
    mean_task = d["sweep"] / n
    print()
    print("| measure | value | target |")
    print("|---|---|---|")
    print(f"| 2 workers vs 1, sweep time | {two['sweep']:.1f} s vs {one['sweep']:.1f} s: {speedup:.2f}x | >= 1.6x |")
    print(f"| 2 workers vs 1, whole command | {two['wall']:.1f} s vs {one['wall']:.1f} s: {speedup_wall:.2f}x | - |")
    print(f"| Dask overhead per task (1 worker vs direct) | {per_task:+.2f} s of {mean_task:.1f} s: "
          f"{100 * per_task / mean_task:+.1f} % | < 5 % |")
    print(f"| of it: dispatch, result, table | {dispatch:+.2f} s per task | - |")
    print(f"| of it: the chain inside a worker | {slower:+.2f} s per task | - |")
    cpu = (sum(one["cpu"]) - sum(d["cpu"])) / sum(d["cpu"])
    print(f"| CPU time of the chains, in a worker vs direct | {sum(one['cpu']):.1f} s vs "
          f"{sum(d['cpu']):.1f} s: {100 * cpu:+.1f} % | - |")
    print(f"| cluster start + shutdown (once) | {one['wall'] - one['sweep'] - (d['wall'] - d['sweep']):+.1f} s | - |")
    print(f"| rows identical in the three runs | {'yes' if same else 'NO'} | yes |")
    print(f"| load average before the runs (direct / 1 worker / 2 workers) | {d['load']} / "
          f"{one['load']} / {two['load']} | idle |")
    del pd
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
