"""The `coretray passive-gait` command: the passive limit cycles of the compass walker on a slope."""

from __future__ import annotations

from pathlib import Path

import typer

DEFAULT_BIPED = Path("configs/biped/goswami.yaml")
CHECKOUT = Path(__file__).resolve().parents[2]


def passive_gait(
    biped: Path = typer.Option(DEFAULT_BIPED, "--biped", help="Biped config YAML (masses kg, lengths m); the "
                                                               "pelvis mass is held at the hip."),
    slope_deg: float = typer.Option(None, "--slope-deg", help="Ground slope (deg, falling forward); default: "
                                                              "the config's slope_deg."),
    guess: list[str] = typer.Option([], "--guess", help="A post-strike state q_st,q_sw,qd_st,qd_sw (rad, "
                                                        "rad/s) to start Newton from; repeatable."),
    no_seeds: bool = typer.Option(False, "--no-seeds", help="Only the --guess starts, not the default seeds."),
    output: Path = typer.Option(Path("passive.h5"), "-o", "--output", help="Output artifact (.h5)."),
) -> None:
    """Find the passive period-1 gaits (limit cycles) of the compass walker and their Floquet multipliers."""
    import numpy as np
    from rich.table import Table

    from coretray_cli.commands.common import console, info, progress_bar
    from coretray_cli.config.biped import load_biped
    from coretray_cli.errors import InputError, NoSolutionError
    from coretray_cli.gait.model import model_from_config
    from coretray_cli.gait.passive import default_seeds, run_passive_gait
    from coretray_cli.io.artifacts import write_artifact

    if biped == DEFAULT_BIPED and not biped.exists() and (CHECKOUT / DEFAULT_BIPED).exists():
        biped = CHECKOUT / DEFAULT_BIPED
    cfg = load_biped(biped)
    if slope_deg is not None:
        if not -30.0 < slope_deg < 30.0:
            raise InputError(f"{slope_deg:g} deg is outside (-30, 30) deg", field="--slope-deg")
        cfg = cfg.model_copy(update={"slope_deg": slope_deg})
    guesses = []
    for text in guess:
        try:
            g = [float(v) for v in text.split(",")]
        except ValueError:
            raise InputError(f"cannot read {text!r} as four numbers", field="--guess") from None
        if len(g) != 4:
            raise InputError(f"expected q_st,q_sw,qd_st,qd_sw (4 numbers), got {len(g)}", field="--guess")
        if not all(np.isfinite(g)):
            raise InputError(f"{text!r}: every value must be a finite number (rad, rad/s)", field="--guess")
        guesses.append(g)
    if no_seeds and not guesses:
        raise InputError("with --no-seeds give at least one --guess", field="--guess")
    model = model_from_config(cfg, "bisecting" if cfg.pelvis.model == "torso" else None)
    n = (0 if no_seeds else len(default_seeds(model.p.gamma))) + len(guesses)
    with progress_bar("passive limit cycles", n) as advance:
        run = run_passive_gait(model, guesses, seeds=not no_seeds, progress=advance)
    write_artifact(output, "passive-gait", run.datasets(), attrs=run.attrs(), config=cfg, inputs=[biped])
    table = Table(title=f"passive-gait: {cfg.name}, slope {cfg.slope_deg:g} deg")
    for col in ("period (s)", "step (m)", "q_st", "q_sw", "qd_st", "qd_sw", "|multipliers|", "stable"):
        table.add_column(col, justify="right")
    for lc in run.cycles:
        table.add_row(f"{lc.period:.6f}", f"{lc.step_length:.6f}", *(f"{v:.6f}" for v in lc.x0),
                      ", ".join(f"{abs(m):.4f}" for m in lc.eigenvalues), "yes" if lc.stable else "no")
    console.print(table)
    info(f"{len(run.cycles)} limit cycles ({sum(lc.stable for lc in run.cycles)} stable) from {run.n_seeds} "
         f"starts; wrote {output}")
    if not run.cycles:
        raise NoSolutionError("no passive limit cycle found from these starts; give one with --guess", field="--guess")


def register(app: typer.Typer) -> None:
    """Add ``passive-gait`` to the app."""
    app.command("passive-gait", help="Passive limit cycles of the compass walker on a slope (Newton on the "
                                     "Poincare map): period, step length, post-strike state, Floquet "
                                     "multipliers.")(passive_gait)
