"""How fast the command line answers: ``coretray --help`` and ``coretray STAGE --help``.

    python benchmarks/bench_cli.py [--runs N]

Each command runs as a fresh process (what a user types), N interleaved runs each
(default 9); printed: best and median wall time and the median CPU time (user +
system) of the process, beside two baselines run the same way: the bare
interpreter (``python -c pass``, the floor) and the eager command line, which
imports every command module first, as ``cli.py`` did before its commands were
loaded lazily. Target: ``coretray --help`` under 0.5 s on the 2-core machine.
Other processes disturb the wall clock more than the CPU time; the load average
is printed before and after.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
EAGER = ("import coretray_cli.cli as c, importlib; "
         "[importlib.import_module(m) for m, _ in c.COMMANDS.values()]; c.main(['--help'])")

CASES = {
    "python -c pass (interpreter)": [PY, "-c", "pass"],
    "coretray --help": [PY, "-m", "coretray_cli", "--help"],
    "coretray simulate-tray --help": [PY, "-m", "coretray_cli", "simulate-tray", "--help"],
    "coretray fit-damping --help": [PY, "-m", "coretray_cli", "fit-damping", "--help"],
    "coretray fit-ps --help": [PY, "-m", "coretray_cli", "fit-ps", "--help"],
    "coretray report --help": [PY, "-m", "coretray_cli", "report", "--help"],
    "coretray export --help": [PY, "-m", "coretray_cli", "export", "--help"],
    "coretray track --help": [PY, "-m", "coretray_cli", "track", "--help"],
    "coretray synth --help": [PY, "-m", "coretray_cli", "synth", "--help"],
    "coretray solve-gait --help": [PY, "-m", "coretray_cli", "solve-gait", "--help"],
    "eager: every command imported, then --help": [PY, "-c", EAGER],
}


def _run(argv: list[str]) -> tuple[float, float]:
    """(wall s, CPU s) of one process running ``argv``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True,
                   cwd=ROOT, env=dict(os.environ, COLUMNS="100"))
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=9)
    runs = parser.parse_args(argv).runs
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    for argv_ in CASES.values():   # warm the file cache and the bytecode
        _run(argv_)
    times: dict[str, list[tuple[float, float]]] = {k: [] for k in CASES}
    for _ in range(runs):
        for name, argv_ in CASES.items():
            times[name].append(_run(argv_))
    eager = statistics.median(w for w, _ in times[list(CASES)[-1]])
    print(f"{'command':46s} {'best s':>7s} {'median s':>9s} {'CPU s':>7s} {'eager / this':>12s}")
    for name, samples in times.items():
        walls = [w for w, _ in samples]
        med = statistics.median(walls)
        print(f"{name:46s} {min(walls):7.3f} {med:9.3f} "
              f"{statistics.median(c for _, c in samples):7.3f} {eager / med:11.1f}x")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
