"""Barrier figures for a 2-D domain (paper Figs. 1a and 4b): surface, contour and cell map.

The surface shows B with its zero-level set projected on the floor; the contour map shows B's
level sets with the zero level blue where certified and red (dashed) where leaking, the unsafe
and initial sets, and the numbered leaking regions; the cell map shows the certificate's own
per-cell decisions and needs no candidate.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from abfcert.report.drawing import (
    BOX_LEGEND,
    ZERO_STYLE,
    Scene,
    code_legend,
    draw_boxes,
    draw_codes,
    draw_regions,
    draw_zero_set,
    frame,
)
from abfcert.report.field import Evaluator, Plane, classified_zero_set, nan_joined, sample
from abfcert.report.plotting import Figure, new_figure, styled, to_data_uri

PLANE = Plane(0, 1, {})
SURFACE_SAMPLES = 60
MAX_TRAJECTORIES = 50


def _surface(fig: object, sc: Scene, b: Evaluator) -> None:
    ax = fig.add_subplot(1, 2, 1, projection="3d")  # type: ignore[attr-defined]
    coarse = sample(b, sc.cm, PLANE, (SURFACE_SAMPLES, SURFACE_SAMPLES))
    xx, yy = np.meshgrid(coarse.x, coarse.y)
    ax.plot_surface(
        xx, yy, coarse.z, cmap="viridis", alpha=0.75, linewidth=0, antialiased=True, rasterized=True
    )
    z_floor = float(np.nanmin(coarse.z)) - 0.05 * float(
        np.nanmax(coarse.z) - np.nanmin(coarse.z) or 1.0
    )
    fine = sample(b, sc.cm, PLANE, (4 * SURFACE_SAMPLES, 4 * SURFACE_SAMPLES))
    groups = classified_zero_set(fine, sc.cm, PLANE)
    for name in ("unresolved", "certified", "leaking"):
        xy = nan_joined(groups[name])
        if xy.size:
            ax.plot(xy[:, 0], xy[:, 1], zs=z_floor, zdir="z", **ZERO_STYLE[name])
    ax.set_xlabel(sc.labels[0])
    ax.set_ylabel(sc.labels[1])
    ax.set_zlabel("B")
    ax.set_title("B over the domain (zero level set on the floor)")


TRAJECTORY_COLOUR = "#2e8b57"


def barrier_figure(sc: Scene, b: Evaluator, trajectories: Sequence[np.ndarray] = ()) -> Figure:
    """Surface and contour of B (needs the candidate), recorded trajectories over the level
    sets."""
    with styled():
        fig = new_figure(13.0, 5.0, right=2.9, left=0.2)
        _surface(fig, sc, b)
        ax = fig.add_subplot(1, 2, 2)
        n = 240
        s = sample(b, sc.cm, PLANE, (n, n))
        levels = np.linspace(float(np.nanmin(s.z)), float(np.nanmax(s.z)), 14)
        cf = ax.contourf(s.x, s.y, s.z, levels=levels, cmap="Greys", alpha=0.45)
        ax.contour(s.x, s.y, s.z, levels=levels, colors="#555555", linewidths=0.3)
        fig.colorbar(cf, ax=ax, label="B", shrink=0.85, pad=0.03)
        draw_boxes(ax, sc, PLANE)
        for i, t in enumerate(trajectories[:MAX_TRAJECTORIES]):
            ax.plot(
                t[:, 0],
                t[:, 1],
                color=TRAJECTORY_COLOUR,
                linewidth=0.7,
                alpha=0.8,
                label="recorded trajectories" if i == 0 else None,
            )
        drawn = draw_zero_set(ax, sc, PLANE, b)
        draw_regions(ax, sc, PLANE)
        frame(ax, sc, PLANE, "Level sets of B; zero level by certification")
        fig.legend(
            *ax.get_legend_handles_labels(),
            loc="upper right",
            bbox_to_anchor=(0.995, 0.93),
            frameon=False,
        )
        uri = to_data_uri(fig)
    notes = []
    if "unresolved" in drawn:
        notes.append(
            "Dotted grey: pieces of the plotted zero level that fall outside the boundary cells "
            "because of the plotting resolution; they are not certified."
        )
    return Figure(
        key="barrier",
        title="The barrier B",
        caption=(
            "Left: B as a surface, its zero-level set on the floor. Right: level sets of B with "
            "the zero level solid blue where every touched cell is certified and dashed red where "
            "it is leaking; leaking regions are outlined and numbered R1, R2, … as in the table"
            + (
                "; green: the candidate's recorded closed-loop trajectories. "
                if len(trajectories)
                else ". "
            )
            + "B is evaluated at plotting points in float64 (a picture, not a bound); the colours "
            "come from the certificate's cell decisions."
        ),
        alt="Surface and contour plots of B, its zero level set coloured by certification.",
        data_uri=uri,
        notes=notes,
    )


def cell_map_figure(sc: Scene) -> Figure:
    """The certificate's per-cell decisions over the 2-D domain (no candidate needed)."""
    with styled():
        fig = new_figure(8.6, 5.6, right=2.2)
        ax = fig.add_subplot(1, 1, 1)
        draw_codes(ax, sc, PLANE)
        draw_boxes(ax, sc, PLANE)
        draw_regions(ax, sc, PLANE)
        frame(ax, sc, PLANE, "Cell decisions of the checker")
        code_legend(ax, sc, set(np.unique(sc.cm.status).tolist()))
        uri = to_data_uri(fig)
    return Figure(
        key="cells",
        title="Cell decisions",
        caption=(
            "Every grid cell as the checker decided it: outside (white), inside (pale green), "
            f"{sc.certified_name} boundary (blue), undecided boundary (light red, ▲ markers), "
            f"{sc.violation_name} (dark red, × markers)." + BOX_LEGEND
        ),
        alt="Map of the grid cells coloured and marked by the checker's decision.",
        data_uri=uri,
    )
