"""Helpers shared by the command modules: console output and progress bars."""

from __future__ import annotations

import contextlib
import sys
from typing import Callable, Iterator

from rich.console import Console
from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn,
                           TimeElapsedColumn, TimeRemainingColumn)

# Off a terminal (logs, make) rich would wrap tables at 80 columns; give them room.
console = Console(highlight=False, width=None if sys.stdout.isatty() else 160)
err_console = Console(stderr=True, highlight=False)

#: A progress callback: called with the number of work units just completed.
ProgressFn = Callable[[int], None]


@contextlib.contextmanager
def progress_bar(description: str, total: int | None) -> Iterator[ProgressFn]:
    """A rich progress bar on stderr (hidden when stderr is not a terminal).

    Yields a callback ``advance(n)`` for the library function to call.
    """
    if not sys.stderr.isatty():
        yield lambda n=1: None
        return
    columns = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
               TimeElapsedColumn(), TimeRemainingColumn()]
    with Progress(*columns, console=err_console, transient=True) as prog:
        task = prog.add_task(description, total=total)
        yield lambda n=1: prog.advance(task, n)


def info(message: str) -> None:
    """Print a line of the run's summary to stdout."""
    console.print(message)


def warn(message: str) -> None:
    """Print a warning to stderr."""
    err_console.print(f"[yellow]warning:[/yellow] {message}")
