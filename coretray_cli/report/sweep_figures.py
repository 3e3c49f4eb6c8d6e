"""The design map of a sweep (``coretray report --sweep results/``).

* ``sweep_design_map.png``: for each TL (columns) and each combination of the other
  varying design axes (rows), the first two varying axes as a grid of cells coloured by
  the largest hip torque (N m) of a valid gait (one that passes every check), its step
  time t_f (s) written beside;
  a design without one shows why: ``no gait`` (with ``ps_deviation_needed`` in cm where
  the solver gives it), ``invalid`` (a gait whose strike or swing fails the checks), or
  the stage its chain failed in. A star marks the best design of each TL.
* ``sweep_feasibility.png``: every design (rows) against every TL (columns), same colours.
* ``sweep_best.csv``: the best designs per TL, lowest objective among valid gaits first
  (ranked among the designs solved for the same objective).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from coretray_cli.report.style import COLORS, new_figure, save_figure, set_title, styled

#: Most TL columns drawn in the design map (evenly chosen when there are more).
MAX_TL_PANELS = 6
#: Most designs drawn as rows of the feasibility map.
MAX_DESIGN_ROWS = 80
#: Designs listed per TL in sweep_best.csv.
BEST_PER_TL = 3
_FAILED = "#F4CCCC"
_NOGAIT = "#BBBBBB"
_INVALID = "#E6E6E6"


def varying_axes(df: Any, axes: list[str]) -> list[str]:
    """The design ``axes`` that take more than one value in the table ``df``."""
    return [a for a in axes if a in df.columns and df[a].nunique(dropna=False) > 1]


def _ordered(values) -> list:
    uniq = list(dict.fromkeys(values))
    try:
        return sorted(uniq, key=float)
    except (TypeError, ValueError):
        return uniq


def _fmt(v: Any) -> str:
    if isinstance(v, (float, np.floating)):
        return f"{v:g}"
    return str(v)


def best_designs(df: Any, axes: list[str], per_tl: int = BEST_PER_TL):
    """The best ``per_tl`` designs per TL (and objective) of the sweep table ``df``: valid
    gaits, lowest objective first (ties by t_f, then design key), with the design ``axes``
    as columns. A TL without a valid gait has no entry."""
    import pandas as pd

    ok = df[df["valid"].astype(bool)]
    name = "objective_name" if "objective_name" in df.columns else None
    cols = ["TL", "design"] + [a for a in axes if a in df.columns] + \
        ([name] if name else []) + ["objective", "t_f", "peak_u1", "peak_u2", "min_FN", "local_defect"]
    out = []
    keys = ["TL", name] if name else ["TL"]
    for _, group in ok.groupby(keys, sort=True):
        g = group.sort_values(["objective", "t_f", "design"]).head(per_tl)
        g = g[cols].copy()
        g.insert(1, "rank", np.arange(1, len(g) + 1))
        out.append(g)
    if not out:
        return pd.DataFrame(columns=["TL", "rank"] + cols[1:])
    return pd.concat(out, ignore_index=True).sort_values(["TL", "rank"], kind="stable")


def _cell(row: Any) -> tuple[float, str, str]:
    """(t_f or NaN, face colour, text) of one (design, TL) cell."""
    if row["status"] != "ok":
        return math.nan, _FAILED, f"failed\n({row['stage']})"
    if bool(row["valid"]):
        return float(row["peak_u1"]), "", f"{row['peak_u1']:.1f} N m\n{row['t_f']:.2f} s"
    if bool(row["feasible"]):
        return math.nan, _INVALID, "invalid"
    dev = row.get("ps_deviation_needed", math.nan)
    if dev is not None and np.isfinite(dev):
        return math.nan, _NOGAIT, f"no gait\n{100 * dev:.1f} cm"
    return math.nan, _NOGAIT, "no gait"


def _tl_panels(tls: list) -> list:
    if len(tls) <= MAX_TL_PANELS:
        return tls
    idx = np.unique(np.round(np.linspace(0, len(tls) - 1, MAX_TL_PANELS)).astype(int))
    return [tls[i] for i in idx]


def _title(meta: dict) -> str:
    return (f"sweep {meta.get('name', '?')}: {meta.get('n_designs', '?')} designs, "
            f"{meta.get('n_ok', '?')} ok, {meta.get('n_failed', '?')} failed; objective "
            f"{meta.get('objective', '?')}, N = {meta.get('intervals', '?')}")


def make_design_map(df: Any, meta: dict, path: str | Path) -> Path:
    """The design map (module docstring) of the sweep table ``df`` as a PNG at ``path``;
    ``meta`` is the table's metadata (its design axes, counts and units)."""
    from matplotlib import cm, colors

    axes = list(meta.get("design_axes", []))
    vary = varying_axes(df, axes)
    xa = vary[0] if vary else None
    ya = vary[1] if len(vary) > 1 else None
    facet = vary[2:]
    tls = _tl_panels(sorted(df["TL"].unique()))
    xs = _ordered(df[xa]) if xa else [None]
    ys = _ordered(df[ya]) if ya else [None]
    groups = list(dict.fromkeys(tuple(r) for r in df[facet].itertuples(index=False))) if facet else [()]
    best = best_designs(df, axes, per_tl=1)
    best_keys = {(float(r.TL), r.design) for r in best.itertuples()}
    valid_tf = df.loc[df["valid"].astype(bool), "peak_u1"]
    lo, hi = (float(valid_tf.min()), float(valid_tf.max())) if len(valid_tf) else (0.0, 1.0)
    norm = colors.Normalize(vmin=lo, vmax=hi if hi > lo else lo + 1e-3)
    cmap = cm.viridis
    n_r, n_c = len(groups), len(tls)
    with styled():
        fig = new_figure((min(max(6.0, 2.3 + 2.2 * n_c), 16), min(1.5 + (0.45 * len(ys) + 0.9) * n_r, 22)))
        grid = fig.subplots(n_r, n_c, squeeze=False, sharex=True, sharey=True)
        for i, group in enumerate(groups):
            sub = df
            for a, v in zip(facet, group):
                sub = sub[sub[a] == v]
            for j, tl in enumerate(tls):
                ax = grid[i][j]
                ax.grid(False)
                here = sub[np.isclose(sub["TL"], tl)]
                for ix, xv in enumerate(xs):
                    for iy, yv in enumerate(ys):
                        cell = here
                        if xa:
                            cell = cell[cell[xa] == xv]
                        if ya:
                            cell = cell[cell[ya] == yv]
                        if cell.empty:
                            continue
                        row = cell.iloc[0]
                        tf, face, text = _cell(row)
                        fc = cmap(norm(tf)) if np.isfinite(tf) else face
                        ax.add_patch(_rect(ix, iy, fc, hatch="//" if row["status"] != "ok" else None))
                        dark = np.isfinite(tf) and norm(tf) < 0.6
                        ax.text(ix, iy, text, ha="center", va="center", fontsize=7,
                                color="white" if dark else "black")
                        if (float(tl), row["design"]) in best_keys:
                            ax.plot(ix + 0.36, iy + 0.3, marker="*", ms=9, color=COLORS["selected"],
                                    mec="white", mew=0.6)
                ax.set_xlim(-0.5, len(xs) - 0.5)
                ax.set_ylim(-0.5, len(ys) - 0.5)
                ax.set_xticks(range(len(xs)), [_fmt(v) for v in xs] if xa else [""])
                ax.set_yticks(range(len(ys)), [_fmt(v) for v in ys] if ya else [""])
                if i == 0:
                    ax.set_title(f"TL = {tl:g} m")
                if i == n_r - 1 and xa:
                    ax.set_xlabel(_label(xa, meta))
                if j == 0:
                    head = ", ".join(f"{a} = {_fmt(v)}" for a, v in zip(facet, group))
                    ax.set_ylabel((head + "\n" if head else "") + (_label(ya, meta) if ya else ""))
        fig.colorbar(cm.ScalarMappable(norm=norm, cmap=cmap), ax=grid, shrink=0.8,
                     label="largest hip torque of a valid gait (N m)")
        note = "" if len(tls) == df["TL"].nunique() else f" ({len(tls)} of {df['TL'].nunique()} TL shown)"
        set_title(fig, "Design map: hip torque and step time of a valid gait; star = best design per TL"
                  + note,
                  _title(meta))
        return save_figure(fig, path)


def _label(axis: str, meta: dict) -> str:
    units = meta.get("_units", {}).get(axis, "")
    return f"{axis} ({units})" if units and units not in ("text", "1") else axis


def _rect(x: float, y: float, fc: Any, hatch: str | None = None):
    from matplotlib.patches import Rectangle
    return Rectangle((x - 0.48, y - 0.46), 0.96, 0.92, facecolor=fc, edgecolor="white",
                     hatch=hatch, linewidth=0.8)


def make_feasibility_map(df: Any, meta: dict, path: str | Path) -> Path:
    """Every design (rows) of the sweep table ``df`` against every TL (columns) as a PNG
    at ``path``; ``meta`` is the table's metadata."""
    from matplotlib import cm, colors

    axes = list(meta.get("design_axes", []))
    vary = varying_axes(df, axes) or axes[:1]
    designs = list(dict.fromkeys(df.sort_values("design_index")["design"]))
    shown = designs[:MAX_DESIGN_ROWS]
    tls = sorted(df["TL"].unique())
    valid_tf = df.loc[df["valid"].astype(bool), "peak_u1"]
    lo, hi = (float(valid_tf.min()), float(valid_tf.max())) if len(valid_tf) else (0.0, 1.0)
    norm = colors.Normalize(vmin=lo, vmax=hi if hi > lo else lo + 1e-3)
    with styled():
        fig = new_figure((min(max(6.5, 4.0 + 0.55 * len(tls)), 16), min(2.0 + 0.28 * len(shown), 24)))
        ax = fig.subplots()
        ax.grid(False)
        labels = []
        for iy, key in enumerate(shown):
            rows = df[df["design"] == key]
            first = rows.iloc[0]
            labels.append(", ".join(_fmt(first[a]) for a in vary) + f"  [{key[:6]}]")
            for row in rows.itertuples(index=False):
                r = row._asdict()
                tf, face, text = _cell(r)
                ix = tls.index(r["TL"])
                ax.add_patch(_rect(ix, iy, cm.viridis(norm(tf)) if np.isfinite(tf) else face,
                                   hatch="//" if r["status"] != "ok" else None))
                if not np.isfinite(tf) and len(tls) <= 12:
                    ax.text(ix, iy, text.split("\n")[0], ha="center", va="center", fontsize=6)
        ax.set_xlim(-0.5, len(tls) - 0.5)
        ax.set_ylim(len(shown) - 0.5, -0.5)
        step = max(1, len(tls) // 12)
        ax.set_xticks(range(0, len(tls), step), [f"{t:g}" for t in tls[::step]])
        ax.set_yticks(range(len(shown)), labels, fontsize=7)
        ax.set_xlabel("TL (m)")
        ax.set_ylabel(", ".join(vary))
        fig.colorbar(cm.ScalarMappable(norm=norm, cmap=cm.viridis), ax=ax, shrink=0.8,
                     label="largest hip torque of a valid gait (N m)")
        more = f"; first {len(shown)} of {len(designs)} designs" if len(designs) > len(shown) else ""
        set_title(fig, "Gaits over TL per design; grey: no gait, hatched: chain failed" + more,
                  _title(meta))
        return save_figure(fig, path)


def make_sweep_report(sweep: str | Path, outdir: str | Path) -> tuple[list[Path], list[str], list[str]]:
    """The sweep's figures and ``sweep_best.csv`` in ``outdir``; returns (files, notes,
    one line per TL naming its best design)."""
    from coretray_cli.sweep.results import read_table

    df, units, meta = read_table(sweep)
    if meta.get("chain", "decoupled") != "decoupled":
        from coretray_cli.errors import InputError
        raise InputError("a coupled sweep's table: the sweep figures are drawn for the decoupled "
                         "chain only for now; read the table with pandas (pd.read_parquet)",
                         file=sweep)
    meta = dict(meta, _units=units)
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    files = [make_design_map(df, meta, out / "sweep_design_map.png"),
             make_feasibility_map(df, meta, out / "sweep_feasibility.png")]
    best = best_designs(df, list(meta.get("design_axes", [])))
    csv = out / "sweep_best.csv"
    header = {c: (f"{c} [{units[c]}]" if units.get(c) not in (None, "", "text") else c)
              for c in best.columns}
    best.rename(columns=header).to_csv(csv, index=False)
    files.append(csv)
    notes, lines = [], []
    if not meta.get("complete", True):
        notes.append(f"the sweep table {sweep} is incomplete (an interrupted run): rerun the sweep")
    for tl in sorted(df["TL"].unique()):
        top = best[np.isclose(best["TL"], tl) & (best["rank"] == 1)]
        if top.empty:
            lines.append(f"TL = {tl:g} m: no design has a valid gait")
        for _, r in top.iterrows():
            what = ", ".join(f"{a} = {_fmt(r[a])}" for a in varying_axes(df, list(meta.get("design_axes", []))))
            kind = f" {r['objective_name']}" if "objective_name" in r else ""
            lines.append(f"TL = {tl:g} m: best design {r['design']} ({what or 'the only one'}), "
                         f"t_f = {r['t_f']:.3f} s, hip torque up to {r['peak_u1']:.2f} N m, "
                         f"objective{kind} {r['objective']:.4g}")
    return files, notes, lines
