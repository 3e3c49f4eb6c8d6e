"""The `coretray track` command."""

import typer


def register(app: typer.Typer) -> None:
    """Add the command to the app (filled in with the stage)."""
