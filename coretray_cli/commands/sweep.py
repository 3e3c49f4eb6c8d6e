"""The `coretray sweep` command: a design-space sweep, one Dask task per design."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

DEFAULT_MAX_TASKS = 10_000


def sweep(
    spec: Path = typer.Argument(..., help="Sweep YAML (configs/sweeps/*.yaml): base tray and "
                                          "walker, the axes, tilt inputs, TL grid (m)."),
    output: Path = typer.Option(..., "-o", "--output",
                                help="Results folder: sweep.parquet (one row per design and TL, "
                                     "SI units in the field metadata) and designs/<key>/ with "
                                     "each design's artifacts. Rerunning resumes."),
    scheduler: Optional[str] = typer.Option(
        None, "--scheduler", help="An existing Dask scheduler: its address (tcp://host:8786) "
                                  "or a scheduler file (JSON). Default: a local cluster."),
    workers: Optional[int] = typer.Option(
        None, "--workers", help="Worker processes of the local cluster (count, one thread each); "
                                "default one per core."),
    max_tasks: int = typer.Option(DEFAULT_MAX_TASKS, "--max-tasks", min=1,
                                  help="Refuse a sweep of more designs (tasks, count) than this "
                                       "unless --yes."),
    yes: bool = typer.Option(False, "--yes", help="Run a sweep larger than --max-tasks."),
    retry_failed: bool = typer.Option(False, "--retry-failed",
                                      help="Run again the designs that failed in an earlier run "
                                           "(finished ones are always skipped)."),
    dry_run: bool = typer.Option(False, "--dry-run",
                                 help="Validate the sweep and list its designs; run nothing."),
) -> None:
    """Run every design of a sweep through its chain (simulate-tray, fit-ps, solve-gait; or,
    with ``chain: coupled``, the coupled walker's solve-gait --tray)."""
    from coretray_cli.commands.common import info
    from coretray_cli.errors import InputError, NoSolutionError
    from coretray_cli.io.artifacts import command_line
    from coretray_cli.sweep import execute
    from coretray_cli.sweep.results import check_output, write_manifest
    from coretray_cli.sweep.spec import load_sweep

    sw = load_sweep(spec)
    n = sw.n_designs
    lengths = " x ".join(f"{k} {v}" for k, v in sw.axis_lengths().items())
    if n > max_tasks and not yes:
        raise InputError(f"the axes multiply to {n:,} designs ({lengths}), more than --max-tasks "
                         f"{max_tasks:,}; pass --yes to run them all", file=spec, field="axes")
    info(f"sweep {sw.name!r}: {n} design{'s' * (n != 1)} ({lengths}) x {len(sw.tls)} step "
         f"length{'s' * (len(sw.tls) != 1)} = {n * len(sw.tls)} rows")
    if dry_run:
        for d in sw.designs():
            info(f"  {d.folder_name}  {d.label()}")
        return
    check_output(output, sw.name)
    plan = execute.plan_sweep(sw, output, retry_failed=retry_failed)
    command = command_line()
    connection = None
    if plan.pending:
        connection = execute.connect(scheduler, workers)
    try:
        write_manifest(output, sw, command)
        if plan.records:
            info(f"{len(plan.records)} design(s) finished in an earlier run: skipped")
        if connection is not None:
            info(f"running {len(plan.pending)} task(s) on a {connection.description}")
            link = connection.dashboard
            if link:
                info(f"Dask dashboard: {link}" + ("" if _has_bokeh() else
                                                  "  (needs bokeh >= 3.1 to show the task stream)"))
            if connection.cluster is None and connection.n_workers() == 0:
                info("the scheduler has no workers yet: the tasks wait for them")
        outcome = _run(sw, output, plan, connection, command)
    finally:
        if connection is not None:
            connection.close()
    _summary(outcome, sw)
    if not outcome.any_ok:
        raise NoSolutionError(f"no design succeeded ({outcome.n_failed} failed); the table "
                              f"{outcome.table} lists why")


def _short(error: str) -> str:
    """The reason of an error without its numbers in parentheses (to group like reasons)."""
    return error.split(" (")[0]


def _has_bokeh() -> bool:
    import importlib.util
    return importlib.util.find_spec("bokeh") is not None


def _run(sw, output, plan, connection, command):
    import sys

    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from coretray_cli.commands.common import err_console, info
    from coretray_cli.sweep import execute

    total = len(plan.pending)
    if not sys.stderr.isatty():
        state = {"n": 0}

        def on_record(d, rec):
            state["n"] += 1
            what = ("ok" if rec.get("status") == "ok" else
                    f"failed at {rec.get('stage')}: {_short(rec.get('error', ''))}")
            info(f"  [{state['n']}/{total}] {d.folder_name} ({d.label()}) {what} "
                 f"({rec.get('task_time_s', float('nan')):.1f} s)")

        return execute.run_sweep(sw, output, plan, connection, command=command, on_record=on_record)
    columns = [TextColumn("{task.description}"), BarColumn(),
               TextColumn("{task.completed}/{task.total} done, {task.fields[failed]} failed, "
                          "{task.fields[running]} running"),
               TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn()]
    with Progress(*columns, console=err_console, transient=True) as prog:
        bar = prog.add_task("sweep", total=total, failed=0, running=0)

        def progress(done, failed, running, n):
            prog.update(bar, completed=done, failed=failed, running=running)

        return execute.run_sweep(sw, output, plan, connection, command=command,
                                 progress=progress)


def _summary(outcome, sw) -> None:
    from collections import Counter

    from coretray_cli.commands.common import info

    info(f"{outcome.n_ok} design(s) ok, {outcome.n_failed} failed "
         f"({outcome.n_run} run now, {outcome.n_resumed} from an earlier run) in "
         f"{outcome.elapsed_s:.1f} s")
    reasons = Counter((stage, _short(err)) for _, stage, err in outcome.failures)
    for (stage, err), k in reasons.most_common(5):
        info(f"  {k} failed at {stage}: {err}")
    if len(reasons) > 5:
        info(f"  ... {len(reasons) - 5} other reasons: see the table's error column")
    valid = feasible = elastic = 0
    for rec in outcome.records.values():
        for row in rec.get("gait", []):
            valid += bool(row.get("valid"))
            feasible += bool(row.get("feasible"))
            elastic += bool(row.get("answered")) and not row.get("valid")
    if sw.chain == "coupled":
        info(f"{outcome.n_rows} rows: {feasible} coupled gaits feasible, {valid} checked (strikes, "
             f"one forward swing, defect, the tilt motor's limits), {elastic} more with an elastic "
             f"answer; wrote {outcome.table}")
        return
    info(f"{outcome.n_rows} rows: {feasible} gaits feasible, {valid} with valid strikes and one "
         f"forward swing; wrote {outcome.table}")


def register(app: typer.Typer) -> None:
    """Add `coretray sweep` to the app."""
    app.command("sweep", help="Design-space sweep on Dask: every combination of tray keys, tilt "
                              "inputs, pelvis models and step-time modes through simulate-tray, "
                              "fit-ps and the solve-gait TL sweep (or, chain: coupled, each tray "
                              "on the coupled walker); a Parquet table of the results.")(sweep)
