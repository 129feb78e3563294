"""Barrier figure for a 1-D domain: B's graph above a strip of the cell decisions."""

from __future__ import annotations

import numpy as np
from matplotlib.colors import BoundaryNorm, ListedColormap

from abfcert.report.cellmap import UNDECIDED, VIOLATION
from abfcert.report.drawing import CODE_COLOURS, Scene, code_legend
from abfcert.report.plotting import Figure, new_figure, styled, to_data_uri


def line_figure(sc: Scene) -> Figure:
    cm = sc.cm
    e = cm.edges[0]
    with styled():
        fig = new_figure(9.5, 4.0, right=2.2)
        ax, strip = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [6, 1]})
        if sc.b is not None:
            x = np.linspace(e[0], e[-1], 2000)
            ax.plot(x, sc.b(x[:, None]), color="black", linewidth=1.2, label="B")
            ax.axhline(0.0, color="black", linewidth=0.5, linestyle=":")
            ax.legend(loc="lower right", frameon=False)
        cmap = ListedColormap(list(CODE_COLOURS))
        strip.pcolormesh(
            e,
            [0.0, 1.0],
            cm.status[None, :],
            cmap=cmap,
            norm=BoundaryNorm(np.arange(-0.5, 5.5), cmap.N),
            shading="flat",
        )
        centres = 0.5 * (e[:-1] + e[1:])
        for code, marker in ((UNDECIDED, "^"), (VIOLATION, "x")):
            ks = np.flatnonzero(cm.status == code)
            strip.scatter(centres[ks], np.full(ks.size, 0.5), marker=marker, s=12, c="black")
        strip.set_yticks([])
        strip.set_xlim(e[0], e[-1])
        strip.set_xlabel(sc.labels[0])
        ax.set_ylabel("B")
        ax.set_title("B (top) and the cell decisions (strip)")
        code_legend(ax, sc, set(np.unique(cm.status).tolist()))
        uri = to_data_uri(fig)
    return Figure(
        key="line",
        title="The barrier B",
        caption=(
            "B over the 1-D domain (float64 samples, with the candidate) and, in the strip, each "
            "cell's decision (▲ undecided, × violation)."
        ),
        alt="Graph of B over one dimension with a strip of cell decisions.",
        data_uri=uri,
    )
