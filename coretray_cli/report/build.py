"""Make every figure whose inputs are given: the body of ``coretray report``."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import yaml

from coretray_cli.errors import InputError, NoSolutionError
from coretray_cli.report import sources
from coretray_cli.report.animation import make_walker_animation
from coretray_cli.report.coupled_figures import (design_rows, is_coupled, load_coupled, make_coupled_gait,
                                                make_coupled_sweep, make_design_row)
from coretray_cli.report.gait_figures import make_fig4c, make_fig4d, make_tl_sweep
from coretray_cli.report.ps_figures import make_fig4a, make_fig4b
from coretray_cli.report.tray_figures import make_fig3b, make_fig3cd
from coretray_cli.report.walker import load_elastic_gait, load_gait

#: Summary of a report written beside the figures (files, RMS numbers, skipped figures).
SUMMARY_NAME = "report.yaml"


@dataclass
class ReportResult:
    """What :func:`build_report` made: files in order, RMS per comparison (deg), skips."""

    files: list[Path] = field(default_factory=list)
    rms_deg: dict[str, float] = field(default_factory=dict)
    skipped: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def _compare_panel(k: int, track, used: set) -> str:
    """Fig. 3c for the end-to-end run, 3d for the reversing one (the track's ``kind``
    attr, from run.yaml); otherwise by position: 3c, 3d, then 3cd-<k>."""
    panel = {"end_to_end": "3c", "reversing": "3d"}.get(str(track.attrs.get("kind", "")))
    if panel is None or panel in used:
        panel = next((p for p in ("3c", "3d") if p not in used), f"3cd-{k}")
    used.add(panel)
    return panel


def _recorded_source(ps_path: Any) -> Path | None:
    """The track/simulation a fit-ps artifact was fitted to, if that file still exists."""
    art = sources.load(ps_path, "fit-ps")
    for entry in art.inputs:
        p = Path(str(entry.get("path", "")))
        if p.suffix != ".h5":
            continue
        for candidate in (p, Path(art.path).parent / p.name):   # as recorded, or beside the fit
            if candidate.is_file():
                return candidate
    return None


def _add_fig3b(res: ReportResult, out: Path, designs: Sequence[Any]) -> None:
    """Fig. 3b of the tray ``designs`` into ``out``, recorded in ``res`` (or its skip)."""
    if designs:
        res.files.append(make_fig3b(list(designs), out / "fig3b_tray_designs.png"))
    else:
        res.skipped.append("Fig. 3b (tray designs): no --designs given")


def _add_fig3cd(res: ReportResult, out: Path, compares: Sequence[tuple[Any, Any]]) -> None:
    """Figs. 3c, 3d of the (simulation, track) ``compares`` into ``out``, files and RMS in ``res``."""
    if not compares:
        res.skipped.append("Figs. 3c/3d (simulated vs measured): no --compare/--track pair given")
        return
    used: set = set()
    for k, (sim, track) in enumerate(compares):
        track_art = sources.load(track, "track", ("time", "theta", "found"))
        run = sources.run_name(track_art)
        panel = _compare_panel(k, track_art, used)
        path, rms = make_fig3cd(sim, track_art, out / f"fig{panel}_{run}_sim_vs_measured.png",
                                panel=panel)
        res.files.append(path)
        res.rms_deg[run if run not in res.rms_deg else f"{run}_{k}"] = rms


def _add_ps_figures(res: ReportResult, out: Path, ps: Any, ps_source: Any) -> None:
    """Figs. 4a, 4b of the fit-ps artifact ``ps`` (and ``ps_source``) into ``out``, recorded in ``res``."""
    if ps is None:
        what = "--ps-source given without --ps" if ps_source is not None else "no --ps given"
        res.skipped.append(f"Figs. 4a/4b (pelvis path PS): {what}")
        return
    if ps_source is None:
        ps_source = _recorded_source(ps)
        if ps_source is not None:
            res.notes.append(f"Fig. 4a uses the fit's recorded input {ps_source}")
    if ps_source is not None:
        res.files.append(make_fig4a(ps, ps_source, out / "fig4a_ball_x_round_trips.png"))
    else:
        res.skipped.append("Fig. 4a (ball x(t)): no --ps-source given and the fit's "
                           "recorded input is not found")
    res.files.append(make_fig4b(ps, out / "fig4b_ps_fit.png"))


def _add_coupled_figures(res: ReportResult, out: Path, gait_art: Any, tl: float) -> None:
    """Coupled TL sweep and the coupled gait nearest ``tl`` (m) of ``gait_art`` into ``out``, in ``res``."""
    res.files.append(make_coupled_sweep(gait_art, out / "coupled_tl_sweep.png"))
    try:
        g = load_coupled(gait_art, tl)
    except NoSolutionError as exc:
        res.skipped.append(f"the coupled gait figure: {exc.reason}")
        return
    if abs(g["tl"] - tl) > 1e-9:
        res.notes.append(f"no feasible coupled gait at TL = {tl:g} m; using the nearest, TL = {g['tl']:g} m")
    res.files.append(make_coupled_gait(gait_art, out / f"coupled_gait_TL{g['tl']:.3f}.png", tl=g["tl"]))


def _gait_notes(res: ReportResult, g: Any, tl: float) -> None:
    """Notes in ``res`` on the gait ``g`` drawn for the asked-for ``tl`` (m): elastic, nearest, supported."""
    if g.elastic:
        res.notes.append(f"no step length has a gait; drawing the elastic answer at TL = {g.tl:g} m "
                         f"(ps_deviation_needed = {1e3 * g.number('ps_deviation_needed'):.3g} mm)")
    elif abs(g.tl - tl) > 1e-9:
        res.notes.append(f"no feasible gait at TL = {tl:g} m; using the nearest, TL = {g.tl:g} m")
    if g.externally_supported:
        res.notes.append(f"{g.pelvis} pelvis: the gaits are externally supported (the rail's "
                         f"support moment is supplied by nothing on the walker)")


def _add_gait_figures(res: ReportResult, out: Path, gait_art: Any, gait_compare: Sequence[Any],
                      tl: float, n_steps: int, fps: float) -> None:
    """TL sweep of ``gait_art`` beside ``gait_compare``, Figs. 4c, 4d and the GIF (``n_steps``
    at ``fps``) of its gait at ``tl`` (m), and of the elastic answer there, into ``out``, in ``res``."""
    others = [sources.load(c, "solve-gait") for c in gait_compare]
    res.files.append(make_tl_sweep([gait_art] + others, out / "tl_sweep.png"))
    try:
        g = load_gait(gait_art, tl)
    except NoSolutionError as exc:
        res.skipped.append(f"Figs. 4c/4d and the animation: {exc.reason}")
        return
    _gait_notes(res, g, tl)
    tag = f"TL{g.tl:.3f}" + ("_elastic" if g.elastic else "")
    res.files.append(make_fig4c(g, out / f"fig4c_gait_{tag}.png"))
    res.files.append(make_fig4d(g, out / f"fig4d_frames_{tag}.png"))
    path, _ = make_walker_animation(g, out / f"walker_{tag}.gif", n_steps=n_steps, fps=fps)
    res.files.append(path)
    e = None if g.elastic else load_elastic_gait(gait_art, tl)
    if e is not None and abs(e.tl - g.tl) > 1e-9:   # the asked-for TL has only an elastic answer
        res.notes.append(f"TL = {e.tl:g} m has no gait; its elastic answer (ps_deviation_needed = "
                         f"{1e3 * e.number('ps_deviation_needed'):.3g} mm) is drawn too")
        etag = f"TL{e.tl:.3f}_elastic"
        res.files.append(make_fig4c(e, out / f"fig4c_gait_{etag}.png"))
        res.files.append(make_fig4d(e, out / f"fig4d_frames_{etag}.png"))


def _add_design_rows(res: ReportResult, out: Path, design: Any) -> None:
    """One figure per row of the design artifact ``design`` into ``out``, recorded in ``res``."""
    for row in design_rows(design):
        try:
            res.files.append(make_design_row(design, row, out / f"design_{row}.png"))
        except InputError as exc:
            res.skipped.append(f"design row {row}: {exc.reason}")


def build_report(outdir: str | Path, *, designs: Sequence[Any] = (),
                 compares: Sequence[tuple[Any, Any]] = (), ps: Any = None,
                 ps_source: Any = None, gait: Any = None, gait_compare: Sequence[Any] = (),
                 tl: float = 0.3,
                 n_steps: int = 4, fps: float = 25.0, design: Any = None,
                 progress: Callable[[int], None] = lambda n=1: None) -> ReportResult:
    """Write the figures whose inputs are given into ``outdir``.

    designs : simulate-tray artifacts of several trays under one tilt -> Fig. 3b.
    compares : (simulate-tray, track) pairs -> Figs. 3c, 3d (RMS in ``rms_deg``).
    ps, ps_source : fit-ps artifact and the track/simulation it came from -> Figs. 4a, 4b
        (without ``ps_source`` the fit's recorded input is used when it exists).
    gait, tl : solve-gait artifact and step length (m) -> Figs. 4c, 4d, the TL sweep
        and a GIF of ``n_steps`` steps at ``fps`` frames per second; where that TL has
        only an elastic answer, Figs. 4c, 4d of its gait too.
    gait_compare : further solve-gait artifacts drawn beside ``gait`` in the TL sweep
        (e.g. the paper's variant ``--pelvis level --step-time free``).
        A coupled gait (solve-gait --tray) as ``gait`` -> the coupled TL sweep and the coupled
        gait at ``tl``.
    design : design artifact (design.h5) -> per row the walker against the bench run.
    progress : called with the number of the four figure groups just done.
    Figures whose inputs are missing are listed in ``skipped`` with the reason.
    Refused (:class:`InputError`): nothing to draw, ``tl`` or ``fps`` not positive,
    ``gait_compare`` without ``gait``.
    """
    _check_inputs(designs, compares, ps, ps_source, gait, tl, fps, design)
    if gait_compare and gait is None:
        raise InputError("draws beside --gait in the TL sweep: give --gait too", field="--gait-compare")
    out = Path(outdir)
    res = ReportResult()
    _add_fig3b(res, out, designs)
    progress(1)
    _add_fig3cd(res, out, compares)
    progress(1)
    _add_ps_figures(res, out, ps, ps_source)
    progress(1)
    if gait is not None and is_coupled(sources.load(gait, "solve-gait")):
        _add_coupled_figures(res, out, sources.load(gait, "solve-gait"), tl)
    elif gait is not None:
        _add_gait_figures(res, out, sources.load(gait, "solve-gait"), gait_compare, tl, n_steps, fps)
    else:
        res.skipped.append("Figs. 4c/4d, TL sweep, animation: no --gait given")
    progress(1)
    if design is not None:
        _add_design_rows(res, out, design)
    return res


def pair_compares(compare: Sequence[Any], track: Sequence[Any]) -> list[tuple[Any, Any]]:
    """The n-th ``--compare`` simulation with the n-th ``--track``; refused unless they pair."""
    compare, track = list(compare or []), list(track or [])
    if len(compare) != len(track):
        raise InputError(f"{len(compare)} --compare but {len(track)} --track: give them in "
                         f"pairs (the n-th --compare with the n-th --track)", field="--track")
    return list(zip(compare, track))


def _check_inputs(designs, compares, ps, ps_source, gait, tl: float, fps: float, design=None) -> None:
    if not (designs or compares or ps or ps_source or gait or design):
        raise InputError("nothing to draw: give --designs, --compare/--track, --ps, --gait or --design",
                         field="inputs")
    if not fps > 0:
        raise InputError("must be > 0 frames per second", field="--fps")
    if not tl > 0:
        raise InputError("must be a positive step length in m", field="--tl")


def write_summary(res: ReportResult, outdir: str | Path) -> Path:
    """Write ``report.yaml`` of the report ``res`` (files, RMS numbers in deg, skipped
    figures) into ``outdir``."""
    path = Path(outdir) / SUMMARY_NAME
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"files": [p.name for p in res.files],
            "rms_sim_vs_measured_deg": {k: round(float(v), 6) for k, v in res.rms_deg.items()},
            "skipped": list(res.skipped), "notes": list(res.notes)}
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def check_rms(res: ReportResult, max_rms_deg: float | None) -> None:
    """Raise :class:`NoSolutionError` when a comparison's RMS in the report ``res`` is not
    below ``max_rms_deg`` (deg; None: no check)."""
    if max_rms_deg is None:
        return
    bad = {k: v for k, v in res.rms_deg.items() if not v < max_rms_deg}
    if bad:
        worst = ", ".join(f"{k}: {v:.3f} deg" for k, v in bad.items())
        raise NoSolutionError(f"simulated vs measured RMS above {max_rms_deg:g} deg ({worst})",
                              field="--max-rms-deg")

