"""Sweeps on a real Dask LocalCluster: the rows do not depend on the number of workers, on
an interruption and resume, or on a worker killed mid-task."""

import glob
import os
import signal
import subprocess
import sys
import threading
import time

import pandas as pd
import pytest

from coretray_cli.sweep import execute
from coretray_cli.sweep.results import TIMING_COLUMNS, read_table, write_manifest
from coretray_cli.sweep.spec import load_sweep
from sweep_data import small_spec, write_spec

pytestmark = pytest.mark.slow


def _results(out):
    df, units, meta = read_table(out)
    return df[[c for c in df.columns if c not in TIMING_COLUMNS]], units, meta


class WorkerKiller(threading.Thread):
    """Sends SIGKILL to the worker process that has been running one of ``keys`` for
    ``after`` seconds (once)."""

    def __init__(self, client, keys, after=1.0):
        super().__init__(daemon=True)
        self.client, self.keys, self.after = client, set(keys), after
        self.pids = client.run(os.getpid)          # worker address -> pid
        self.killed = None
        self.stop = threading.Event()

    def run(self):
        seen = {}
        while not self.stop.is_set():
            for addr, keys in self.client.processing().items():
                for k in keys:
                    if k in self.keys:
                        t0 = seen.setdefault((addr, k), time.monotonic())
                        if time.monotonic() - t0 > self.after and addr in self.pids:
                            os.kill(self.pids[addr], signal.SIGKILL)
                            self.killed = (addr, k)
                            return
            time.sleep(0.05)


def _sweep(path, out, workers, kill_while=None):
    sw = load_sweep(path)
    plan = execute.plan_sweep(sw, out)
    conn = execute.connect(None, workers, dashboard_address=":0")
    killer = None
    try:
        write_manifest(out, sw, "test")
        if kill_while is not None:
            keys = [f"coretray-design-{d.key[:32]}" for d in plan.pending if kill_while(d)]
            killer = WorkerKiller(conn.client, keys)
            killer.start()
        outcome = execute.run_sweep(sw, out, plan, conn, command="test")
    finally:
        if killer is not None:
            killer.stop.set()
        conn.close()
    return outcome, killer


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """The small sweep run on one worker: the reference rows."""
    folder = tmp_path_factory.mktemp("sweep")
    path = write_spec(folder, small_spec())
    outcome, _ = _sweep(path, folder / "one_worker", 1)
    return path, outcome, _results(folder / "one_worker")


def test_one_worker_gives_every_row_with_units(small):
    path, outcome, (df, units, meta) = small
    assert outcome.n_designs == 4 and outcome.n_ok == 2 and outcome.n_failed == 2
    assert len(df) == 8 and meta["complete"] and meta["name"] == "small"
    assert list(df["TL"]) == [0.25, 0.3] * 4
    ok = df[df["status"] == "ok"]
    assert set(ok["tilt"]) == {"pump"} and ok["t_f"].notna().all()
    failed = df[df["status"] == "failed"]
    assert set(failed["tilt"]) == {"weak"} and set(failed["stage"]) == {"fit-ps"}
    assert failed["error"].str.contains("never completes a round trip").all()
    assert units["TL"] == "m" and units["t_f"] == "s" and units["tray.R"] == "m"
    assert units["peak_u1"] == "N m" and units["cycle_duration"] == "s"


def test_two_workers_with_one_killed_mid_task_give_the_same_rows(small, tmp_path):
    path, _, (ref, _, _) = small
    # kill -9 the worker running a pump design (the slow ones) once it is 1 s into it
    outcome, killer = _sweep(path, tmp_path / "two_workers", 2,
                             kill_while=lambda d: d.axis_values["tilt"] == "pump")
    assert killer.killed is not None, "no worker was killed"
    assert outcome.n_run == 4 and outcome.n_ok == 2
    df, _, meta = _results(tmp_path / "two_workers")
    assert meta["complete"]
    pd.testing.assert_frame_equal(df, ref, check_exact=True)


def test_an_interrupted_sweep_resumes_to_the_same_rows(small, tmp_path):
    path, _, (ref, _, _) = small
    out = tmp_path / "resumed"
    cmd = [sys.executable, "-m", "coretray_cli", "sweep", str(path), "-o", str(out), "--workers", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while len(glob.glob(str(out / "designs/*/result.json"))) < 2:
        assert proc.poll() is None and time.monotonic() - t0 < 120
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)                 # Ctrl-C halfway
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "run the same command again" in err and "Traceback" not in err
    partial, _, meta = _results(out)
    assert not meta["complete"] and 2 <= partial["design"].nunique() < 4
    done = len(glob.glob(str(out / "designs/*/result.json")))
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert f"{done} design(s) finished in an earlier run: skipped" in res.stdout
    assert f"({4 - done} run now, {done} from an earlier run)" in res.stdout
    df, _, meta = _results(out)
    assert meta["complete"]
    pd.testing.assert_frame_equal(df, ref, check_exact=True)
