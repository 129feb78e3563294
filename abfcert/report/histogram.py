"""The histogram of Lie-derivative lower bounds over boundary cells.

Each boundary cell contributes the worst (smallest) lower bound of L_f B over its final
leaves. A cell is certified when that bound exceeds τ; bins wholly at or below τ are drawn
red and hatched, bins wholly above blue, a bin straddling τ grey.
"""

from __future__ import annotations

import numpy as np

from abfcert.report.plotting import BLUE, GREY, RED, Figure, new_figure, styled, to_data_uri
from abfcert.schema.certificate import Histogram


def histogram_figure(h: Histogram, tau: float, *, boundary: int, estimated: bool) -> Figure | None:
    if not h.counts:
        return None
    edges = np.array(h.edges)
    counts = np.array(h.counts)
    lo, hi = edges[:-1], edges[1:]
    colours = np.where(hi <= tau, RED, np.where(lo > tau, BLUE, GREY))
    with styled():
        fig = new_figure(7.6, 3.6)
        ax = fig.add_subplot(1, 1, 1)
        bars = ax.bar(
            lo, counts, width=hi - lo, align="edge", color=colours, edgecolor="black", linewidth=0.4
        )
        for bar, below in zip(bars, hi <= tau, strict=True):
            if below:
                bar.set_hatch("///")
        ax.axvline(tau, color="black", linestyle="--", linewidth=1.0, label=f"τ = {tau:g}")
        ax.set_xlabel(
            "lower bound of L_f B over the cell (worst leaf)"
            + (" — estimated" if estimated else "")
        )
        ax.set_ylabel("boundary cells")
        ax.set_title("Lie-derivative lower bounds over boundary cells")
        ax.legend(frameon=False)
        uri = to_data_uri(fig)
    extra = []
    if h.below or h.above:
        extra.append(
            f"{h.below:,} cells below and {h.above:,} above the plotted range are not drawn."
        )
    missing = boundary - int(counts.sum()) - h.below - h.above
    if missing > 0:
        extra.append(
            f"{missing:,} boundary cells are not drawn: after refinement none of their leaves "
            "meets B = 0, so they needed no Lie bound."
        )
    return Figure(
        key="histogram",
        title="Lie-derivative lower bounds",
        caption=(
            "Per boundary cell, the smallest lower bound of L_f B over its final leaves. Blue bars "
            "lie above τ (certified by the bound), red hatched bars at or below τ (not certified), "
            "grey bars straddle τ."
        ),
        alt="Histogram of the Lie-derivative lower bounds of the boundary cells.",
        data_uri=uri,
        notes=extra,
    )
