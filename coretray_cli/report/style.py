"""One look for every coretray figure: sizes, colours, fonts, saving.

Figures are built on :class:`matplotlib.figure.Figure` with an Agg canvas, so
nothing depends on a display or on pyplot's global state.
"""

from __future__ import annotations

import contextlib
import textwrap
from pathlib import Path
from typing import Iterator

import matplotlib
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

#: Resolution of saved PNGs (dots per inch).
DPI = 120
#: Default figure size (inches): one column of a paper, readable on screen.
FIGSIZE = (7.0, 4.2)

#: Okabe-Ito palette (colour-blind safe), in the order lines are drawn.
PALETTE = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9",
           "#F0E442", "#000000")
#: Roles that recur across figures.
COLORS = {
    "measured": "#0072B2",    # data points (the paper's blue markers)
    "simulated": "#D55E00",
    "selected": "#D62728",    # the selected round trip (the paper's red markers)
    "fit": "#000000",
    "tilt": "#555555",
    "stance": "#0072B2",
    "swing": "#D55E00",
    "pelvis": "#009E73",
    "ground": "#7F7F7F",
    "infeasible": "#D62728",
}

RC = {
    "font.size": 9.5,
    "axes.titlesize": 10,
    "axes.labelsize": 9.5,
    "legend.fontsize": 8.5,
    "xtick.labelsize": 8.5,
    "ytick.labelsize": 8.5,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "lines.linewidth": 1.4,
    "axes.prop_cycle": matplotlib.cycler(color=list(PALETTE)),
    "savefig.dpi": DPI,
    "figure.dpi": DPI,
    "axes.spines.top": False,
    "axes.spines.right": False,
}


@contextlib.contextmanager
def styled() -> Iterator[None]:
    """Apply coretray's rcParams for the duration of a figure's construction."""
    with matplotlib.rc_context(RC):
        yield


def new_figure(figsize: tuple[float, float] = FIGSIZE) -> Figure:
    """A blank figure of ``figsize`` (in) on its own Agg canvas (call inside :func:`styled`)."""
    fig = Figure(figsize=figsize, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path: str | Path) -> Path:
    """Save ``fig`` as a PNG at :data:`DPI` and return the path (folders are created)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI, format="png")
    return path


def set_title(fig: Figure, title: str, provenance: str = "") -> None:
    """Title of ``fig``: what it shows (``title``), and on a second line which run/config
    made it (``provenance``)."""
    if provenance:
        provenance = textwrap.fill(provenance, width=96, break_long_words=False,
                                   break_on_hyphens=False)
    text = title if not provenance else f"{title}\n{provenance}"
    fig.suptitle(text, fontsize=RC["axes.titlesize"], linespacing=1.4)


def legend_above(ax, ncols: int = 2, **kw) -> None:
    """A frameless legend of ``ncols`` columns just above the axes ``ax``, clear of the data."""
    ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncols=ncols, frameon=False,
              borderaxespad=0.2, **kw)
