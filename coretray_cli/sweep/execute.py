"""Running a sweep's designs as Dask tasks, resuming what is finished.

:func:`connect` gives a Dask client: by default a :class:`distributed.LocalCluster`
with one single-threaded worker process per core (casadi, Ipopt and the compiled
integrators stay inside a worker process; BLAS and OpenMP pools are held to one thread),
or an existing scheduler by address (``tcp://host:8786``) or scheduler file (the JSON
that ``dask scheduler --scheduler-file``, dask-jobqueue and dask-kubernetes write).

:func:`run_sweep` submits one task per design whose folder holds no finished record
(:func:`~coretray_cli.sweep.chain.run_design`); the task's Dask key is derived from the
design key, the hash of its inputs, the coretray version and the solver options. A
worker that dies takes its task with it; the scheduler reruns it on another worker
(Dask's ``allowed-failures``). The rows are written to the Parquet table in the
sweep's order, whatever order the tasks finish in, so the same inputs give the same table.
"""

from __future__ import annotations

import json
import logging
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional

from coretray_cli.errors import CoretrayError, InputError
from coretray_cli.sweep.chain import read_record, run_design
from coretray_cli.sweep.results import (DESIGNS_DIR, TABLE_NAME, build_table, design_rows,
                                        write_table)

#: Seconds to wait for a scheduler to answer.
CONNECT_TIMEOUT_S = 5.0
#: Environment of local worker processes: one thread for every numerical library.
WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
#: Dask settings of local workers. Each task is one long chain in one thread, so the
#: statistical profiler (a thread sampling every 10 ms) only takes the GIL from it, and
#: Dask's aggressive malloc trimming (MALLOC_TRIM_THRESHOLD_ = 64 kB) makes casadi's and
#: numpy's many small allocations return memory to the system over and over.
LOCAL_WORKER_CONFIG = {"distributed.worker.profile.enabled": False,
                       "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}
#: Times a task that raised (not a failed design: that is a record) is retried.
TASK_RETRIES = 1
#: Seconds between progress updates while no task finishes.
POLL_S = 0.25


def local_cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


@dataclass
class Connection:
    """A Dask client and, for a local cluster, the cluster it owns."""

    client: Any
    cluster: Any = None
    description: str = ""

    @property
    def dashboard(self) -> Optional[str]:
        """The Dask dashboard's address when the scheduler serves one, else None."""
        try:
            services = self.client.scheduler_info().get("services", {})
        except Exception:  # noqa: BLE001
            return None
        return self.client.dashboard_link if "dashboard" in services else None

    def n_workers(self) -> int:
        """Workers connected now."""
        return len(self.client.scheduler_info().get("workers", {}))

    def close(self) -> None:
        """Close the client and the local cluster."""
        try:
            self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()


def scheduler_address(text: str) -> str:
    """A scheduler address from ``--scheduler``'s ``text``: an address (``tcp://host:8786``)
    or a scheduler file (JSON with ``address``), InputError (exit 2) when it is neither."""
    if "://" in text:
        return text
    path = Path(text)
    if not path.is_file():
        raise InputError("neither a scheduler address (tcp://host:8786) nor an existing "
                         "scheduler file", file=path, field="--scheduler")
    try:
        address = json.loads(path.read_text(encoding="utf-8"))["address"]
    except (OSError, ValueError, KeyError, TypeError):
        raise InputError("not a Dask scheduler file (JSON with an 'address')", file=path,
                         field="--scheduler") from None
    if not isinstance(address, str) or "://" not in address:
        raise InputError(f"address {address!r} is not a scheduler address", file=path,
                         field="address")
    return address


def connect(scheduler: Optional[str] = None, workers: Optional[int] = None, *,
            timeout_s: float = CONNECT_TIMEOUT_S, dashboard_address: str = ":8787") -> Connection:
    """A client of the given scheduler, or of a new local cluster of ``workers``
    single-threaded processes (default one per core).

    A scheduler that does not answer within ``timeout_s`` (s) raises a CoretrayError with
    exit status 1. ``dashboard_address`` is the local cluster's dashboard (":0": any port).
    """
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None:
        if workers is not None:
            raise InputError("--workers sizes a local cluster; an existing cluster has its own "
                             "workers", field="--workers")
        address = scheduler_address(scheduler)
        try:
            with dask.config.set({"distributed.comm.timeouts.connect": f"{timeout_s}s"}):
                client = Client(address, timeout=f"{timeout_s}s")
        except (OSError, TimeoutError) as exc:
            raise CoretrayError(f"no Dask scheduler answers at {address} within {timeout_s:g} s "
                                f"({exc.__class__.__name__}); is it running and reachable from "
                                f"here?", field="--scheduler", exit_code=1) from None
        return Connection(client, None, f"scheduler {address}")
    n = local_cores() if workers is None else int(workers)
    if n < 1:
        raise InputError("must be >= 1", field="--workers")
    with dask.config.set(LOCAL_WORKER_CONFIG):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               silence_logs=logging.ERROR, env=dict(WORKER_ENV),
                               dashboard_address=dashboard_address,
                               preload=["coretray_cli.sweep.worker_setup"])
    return Connection(Client(cluster), cluster,
                      f"local cluster of {n} single-threaded worker process{'es' * (n != 1)}")


def task_for(sweep: Any, design: Any, out: Path, command: str) -> dict:
    """The plain-data task of one ``design`` of ``sweep`` (see
    :func:`~coretray_cli.sweep.chain.run_design`), its folder under ``out``, ``command``
    recorded in its artifacts."""
    spec = sweep.spec
    tilt = design.tilt
    return {"key": design.key, "folder": str((out / DESIGNS_DIR / design.folder_name).resolve()),
            "command": f"{command} (design {design.folder_name})", "chain": sweep.chain,
            "axis_values": dict(design.axis_values), "tray": design.tray,
            "tilt": None if tilt is None else dict(tilt.spec, label=tilt.label),
            "simulate": spec.simulate.model_dump(mode="json"),
            "fit_ps": spec.fit_ps.model_dump(mode="json"),
            "gait": spec.gait.solver_options(sweep.chain), "pelvis": design.pelvis,
            "step_time": design.step_time, "tl": list(sweep.tls),
            "biped": sweep.biped.model_dump(mode="json"), "versions": {
                k: sweep.shared[k] for k in ("coretray", "casadi")}}


@dataclass
class SweepOutcome:
    """How a sweep went: counts, the table written and the failures."""

    n_designs: int
    n_resumed: int = 0
    n_run: int = 0
    n_ok: int = 0
    n_failed: int = 0
    n_rows: int = 0
    table: Optional[Path] = None
    elapsed_s: float = 0.0
    interrupted: bool = False
    failures: list = field(default_factory=list)    # (design label, stage, error)
    records: dict = field(default_factory=dict)

    @property
    def any_ok(self) -> bool:
        return self.n_ok > 0


#: Progress callback: (done, failed, running, to_run) counts of this run's tasks.
ProgressCallback = Callable[[int, int, int, int], None]


def _lost(design: Any, exc: BaseException, folder: str) -> dict:
    """The record of a task that raised instead of returning one (not written to disk,
    so that a rerun tries the design again)."""
    text = f"{type(exc).__name__}: {exc}"
    if isinstance(exc, OSError):
        text += (f" (the worker could not write {folder}: the output folder must be on a "
                 f"filesystem every worker shares)")
    return {"key": design.key, "status": "failed", "failure": "unexpected", "stage": "task",
            "error": text, "gait": [], "design": {}}


def _finished(record: dict | None, retry_failed: bool) -> bool:
    if record is None:
        return False
    if record.get("status") == "ok":
        return True
    return record.get("failure") == "design" and not retry_failed


@dataclass
class SweepPlan:
    """The designs of a sweep, the records already finished and the designs to run."""

    designs: list
    records: dict
    pending: list


def plan_sweep(sweep: Any, out: Path, *, retry_failed: bool = False) -> SweepPlan:
    """Which designs of ``sweep`` still need running: those whose folder
    ``out/designs/<key>`` holds no finished record (a failed design counts as finished
    unless ``retry_failed``; a task that raised never does)."""
    designs = list(sweep.designs())
    seen: dict[str, Any] = {}
    for d in designs:
        other = seen.setdefault(d.key, d)
        if other is not d:
            raise InputError(f"two designs have the same inputs ({other.label()}; {d.label()}): "
                             f"remove the repeated axis value", file=sweep.path, field="axes")
    records, pending = {}, []
    for d in designs:
        rec = read_record(out / DESIGNS_DIR / d.folder_name, d.key)
        if _finished(rec, retry_failed):
            records[d.key] = rec
        else:
            pending.append(d)
    return SweepPlan(designs, records, pending)


def run_sweep(sweep: Any, out: Path, plan: SweepPlan, connection: Optional[Connection], *,
              command: str, progress: Optional[ProgressCallback] = None,
              on_record: Optional[Callable[[Any, dict], None]] = None) -> SweepOutcome:
    """Run the ``plan``'s pending designs of ``sweep`` on ``connection`` (None when nothing
    is pending) and write the table of all the sweep's rows into ``out``; ``command`` is
    recorded in every artifact.

    ``progress`` is called with the counts as tasks finish; ``on_record(design, record)``
    for each finished task. On KeyboardInterrupt the tasks are cancelled, the table of
    the designs finished so far is written, and a CoretrayError (exit 130) says how to
    resume.
    """
    from distributed import as_completed

    t0 = time.perf_counter()
    designs = plan.designs
    outcome = SweepOutcome(n_designs=len(designs), n_resumed=len(plan.records))
    records = dict(plan.records)
    futures = {}
    client = connection.client if connection is not None else None
    for d in plan.pending:
        task = task_for(sweep, d, out, command)
        fut = client.submit(run_design, task, key=f"coretray-design-{d.key[:32]}",
                            retries=TASK_RETRIES, pure=False)
        futures[fut] = d
    keys = {f.key for f in futures}
    done = failed = 0
    report = progress or (lambda *a: None)
    report(0, 0, 0, len(futures))
    try:
        ac = as_completed(list(futures), with_results=False) if futures else None
        last_poll = 0.0
        while ac is not None and not ac.is_empty():
            batch = ac.next_batch(block=False)
            for fut in batch:
                d = futures[fut]
                try:
                    rec = fut.result()
                except Exception as exc:  # noqa: BLE001 - lost worker, unpicklable, ...
                    rec = _lost(d, exc, str(out / DESIGNS_DIR / d.folder_name))
                fut.release()
                records[d.key] = rec
                done += 1
                failed += rec.get("status") != "ok"
                if on_record is not None:
                    on_record(d, rec)
            now = time.perf_counter()
            if batch or now - last_poll > 1.0:
                running = _running(client, keys)
                last_poll = now
                report(done, failed, running, len(futures))
            if not batch:
                time.sleep(POLL_S)
    except KeyboardInterrupt:
        if futures:
            client.cancel(list(futures))
        outcome.interrupted = True
        for d in futures.values():         # finished on a worker, not yet heard of here
            if d.key not in records:
                rec = read_record(out / DESIGNS_DIR / d.folder_name, d.key)
                if rec is not None:
                    records[d.key] = rec
                    done += 1
    outcome.n_run = done
    outcome.records = records
    _tally(outcome, designs, records)
    outcome.table = _write(sweep, out, designs, records, outcome)
    outcome.elapsed_s = time.perf_counter() - t0
    if outcome.interrupted:
        raise CoretrayError(f"interrupted: the {len(records)} of {len(designs)} designs finished "
                            f"so far are in {outcome.table}; run the same command again to "
                            f"resume (finished designs are skipped)", exit_code=130)
    return outcome


def _running(client: Any, keys: set) -> int:
    try:
        processing = client.processing()
    except Exception:  # noqa: BLE001 - progress only
        return 0
    return sum(1 for ks in processing.values() for k in ks if k in keys)


def _tally(outcome: SweepOutcome, designs: list, records: dict) -> None:
    for d in designs:
        rec = records.get(d.key)
        if rec is None:
            continue
        if rec.get("status") == "ok":
            outcome.n_ok += 1
        else:
            outcome.n_failed += 1
            outcome.failures.append((d.label(), rec.get("stage", ""), rec.get("error", "")))


def _write(sweep: Any, out: Path, designs: list, records: dict, outcome: SweepOutcome) -> Path:
    rows = []
    for d in designs:
        if d.key in records or not outcome.interrupted:
            rows.extend(design_rows(d, records.get(d.key), sweep.tls, chain=sweep.chain))
    outcome.n_rows = len(rows)
    meta = {"name": sweep.name, "spec_sha256": sweep.spec_sha256(), "n_designs": len(designs),
            "n_ok": outcome.n_ok, "n_failed": outcome.n_failed, "tl": list(sweep.tls),
            "chain": sweep.chain, "design_axes": sweep.design_axes, "complete": not outcome.interrupted,
            "objective": sweep.spec.gait.objective, **sweep.shared["gait"],
            "versions": {k: sweep.shared[k] for k in ("coretray", "casadi")}}
    meta = json.loads(json.dumps(meta, default=str))
    table = build_table(rows, sweep.axis_units(), meta, chain=sweep.chain)
    return write_table(out / TABLE_NAME, table)


def direct(sweep: Any, out: Path, command: str = "coretray sweep") -> dict:
    """Run every design's chain of ``sweep`` in this process, one after the other (no
    Dask), into ``out`` with ``command`` recorded: the baseline of the per-task overhead.
    Returns the records by design key."""
    records = {}
    for d in sweep.designs():
        records[d.key] = run_design(task_for(sweep, d, out, command))
    return records

