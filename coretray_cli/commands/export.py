"""The `coretray export` command: an artifact as CSV tables or a MATLAB .mat file."""

from __future__ import annotations

from pathlib import Path

import typer

from coretray_cli.commands.common import info
from coretray_cli.io.artifacts import read_artifact
from coretray_cli.io.export import export_csv, export_mat


def export(
    artifact: Path = typer.Argument(..., help="Any coretray HDF5 artifact."),
    output: Path = typer.Option(..., "-o", "--output",
                                help="CSV: a folder for the tables; MAT: the .mat file."),
    fmt: str = typer.Option("csv", "--format", help="csv (pandas) or mat (MATLAB)."),
) -> None:
    """Write an artifact as CSV tables (headers carry units) or a .mat file."""
    art = read_artifact(artifact)
    if fmt == "csv":
        files = export_csv(art, output)
    elif fmt == "mat":
        files = [export_mat(art, output)]
    else:
        raise typer.BadParameter("must be csv or mat", param_hint="--format")
    for f in files:
        info(f"wrote {f}")


def register(app: typer.Typer) -> None:
    """Add `coretray export` to the app."""
    app.command("export", help="Export an artifact as CSV tables (pandas) or a .mat file "
                               "(MATLAB).")(export)
