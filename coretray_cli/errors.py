"""Errors that reach the user as one clear line.

Every error raised for bad input is a :class:`CoretrayError`. The CLI prints its
message (``file: field: reason``) and exits with :attr:`CoretrayError.exit_code`
without a traceback.
"""

from __future__ import annotations

from pathlib import Path


class CoretrayError(Exception):
    """An error the user can act on.

    Parameters
    ----------
    reason : str
        What is wrong, in words.
    file : path, optional
        The file the problem is in.
    field : str, optional
        The key, column or dataset inside that file.
    exit_code : int
        Process exit status the CLI uses (2 for bad input, 1 for a run that
        finished without an answer, e.g. an infeasible gait).
    """

    def __init__(self, reason: str, *, file: str | Path | None = None,
                 field: str | None = None, exit_code: int = 2):
        self.reason = reason
        self.file = None if file is None else str(file)
        self.field = field
        self.exit_code = exit_code
        super().__init__(self.message)

    @property
    def message(self) -> str:
        parts = [p for p in (self.file, self.field) if p]
        return ": ".join(parts + [self.reason])


class InputError(CoretrayError):
    """Bad input: a config, log, video or artifact that cannot be used (exit 2)."""


class NoSolutionError(CoretrayError):
    """The computation ran but found no acceptable answer (exit 1); ``reason`` and the
    keywords as for :class:`CoretrayError`."""

    def __init__(self, reason: str, **kw):
        kw.setdefault("exit_code", 1)
        super().__init__(reason, **kw)
