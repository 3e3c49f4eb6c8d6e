"""The `coretray export` command: an artifact as CSV tables or a MATLAB .mat file."""

from __future__ import annotations

from pathlib import Path

import typer

from coretray_cli.commands.common import info


def export(
    artifact: Path = typer.Argument(..., help="Any coretray HDF5 artifact."),
    output: Path = typer.Option(..., "-o", "--output",
                                help="CSV: a folder for the tables; MAT: the .mat file."),
    fmt: str = typer.Option("csv", "--format", help="csv (pandas) or mat (MATLAB)."),
) -> None:
    """Write an artifact as CSV tables (headers carry units) or a .mat file."""
    from coretray_cli.io.export import export_artifact

    for f in export_artifact(artifact, output, fmt):
        info(f"wrote {f}")


def register(app: typer.Typer) -> None:
    """Add `coretray export` to the app."""
    app.command("export", help="Export an artifact as CSV tables (pandas) or a .mat file "
                               "(MATLAB).")(export)
