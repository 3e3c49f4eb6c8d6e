"""Helpers shared by the command modules: console output and progress bars.

rich is imported on first output, so that a command's ``--help`` does not pay for it.
"""

from __future__ import annotations

import contextlib
import sys
from functools import lru_cache
from typing import Any, Callable, Iterator

#: A progress callback: called with the number of work units just completed.
ProgressFn = Callable[[int], None]


@lru_cache(maxsize=None)
def _consoles() -> tuple[Any, Any]:
    from rich.console import Console

    # Off a terminal (logs, make) rich would wrap tables at 80 columns; give them room.
    return (Console(highlight=False, width=None if sys.stdout.isatty() else 160),
            Console(stderr=True, highlight=False))


def __getattr__(name: str) -> Any:
    """``console`` and ``err_console``: the rich consoles of stdout and stderr."""
    if name == "console":
        return _consoles()[0]
    if name == "err_console":
        return _consoles()[1]
    raise AttributeError(name)


@contextlib.contextmanager
def progress_bar(description: str, total: int | None) -> Iterator[ProgressFn]:
    """A rich progress bar on stderr (hidden when stderr is not a terminal).

    Yields a callback ``advance(n)`` for the library function to call.
    """
    if not sys.stderr.isatty():
        yield lambda n=1: None
        return
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn,
                               TimeElapsedColumn, TimeRemainingColumn)

    columns = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
               TimeElapsedColumn(), TimeRemainingColumn()]
    with Progress(*columns, console=_consoles()[1], transient=True) as prog:
        task = prog.add_task(description, total=total)
        yield lambda n=1: prog.advance(task, n)


def info(message: str) -> None:
    """Print a line of the run's summary to stdout."""
    _consoles()[0].print(message)


def warn(message: str) -> None:
    """Print a warning to stderr."""
    _consoles()[1].print(f"[yellow]warning:[/yellow] {message}")
