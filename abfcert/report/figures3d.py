"""Barrier figures for 3-D (and higher) domains: boundary-cell scatter and slices (paper Fig. 3a).

The scatter places a point at the centre of every boundary cell: green circles certified, red
triangles undecided, dark-red crosses proven violations (beyond three dimensions, the first
three are shown, a projection). Slices cut the domain through each leaking region, in the
plane of the region's two widest dimensions (relative to the domain), showing the cell
decisions on that layer and, with the candidate, B's zero level coloured by certification.
"""

from __future__ import annotations

import numpy as np

from abfcert.report.cellmap import CERTIFIED, UNDECIDED, VIOLATION
from abfcert.report.drawing import (
    BOX_LEGEND,
    Region,
    Scene,
    draw_boxes,
    draw_codes,
    draw_regions,
    draw_zero_set,
    fixed_text,
    frame,
)
from abfcert.report.field import Plane
from abfcert.report.plotting import DARK_RED, GREEN, RED, Figure, new_figure, styled, to_data_uri

MAX_POINTS = 20_000
MAX_SLICES = 6
KINDS = (
    (CERTIFIED, GREEN, "o", 4, 0.25),
    (UNDECIDED, RED, "^", 14, 0.9),
    (VIOLATION, DARK_RED, "x", 18, 1.0),
)


def _thin(idx: np.ndarray, limit: int) -> np.ndarray:
    if idx.size <= limit:
        return idx
    return idx[:: -(-idx.size // limit)]


def scatter_figure(sc: Scene) -> Figure:
    cm = sc.cm
    with styled():
        fig = new_figure(7.8, 6.4)
        ax = fig.add_subplot(1, 1, 1, projection="3d")
        names = {CERTIFIED: sc.certified_name, UNDECIDED: "undecided", VIOLATION: sc.violation_name}
        for code, colour, marker, size, alpha in KINDS:
            name = names[code]
            idx = cm.cells_with((code,))
            if idx.size == 0:
                continue
            shown = _thin(idx, MAX_POINTS)
            if shown.size < idx.size:
                sc.note(
                    f"The scatter shows {shown.size:,} of {idx.size:,} {name} cells (one in "
                    f"{-(-idx.size // MAX_POINTS)}) to keep the report small; leaking cells "
                    f"are thinned only beyond {MAX_POINTS:,}."
                )
            c = cm.centres(shown)
            ax.scatter(
                c[:, 0],
                c[:, 1],
                c[:, 2],
                c=colour,
                marker=marker,
                s=size,
                alpha=alpha,
                label=f"{name} ({idx.size:,} cells)",
                depthshade=False,
                rasterized=True,
            )
        for r in sc.regions:
            x, y, z = r.centre[:3]
            ax.text(x, y, z, f"R{r.id}", fontsize=9, fontweight="bold", zorder=10)
        for a, setter in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
            setter(cm.edges[a][0], cm.edges[a][-1])
        ax.set_xlabel(sc.labels[0])
        ax.set_ylabel(sc.labels[1])
        ax.set_zlabel(sc.labels[2])
        ax.set_title("Boundary cells of the checker")
        ax.legend(loc="upper left", frameon=False)
        uri = to_data_uri(fig)
    projected = len(cm.dims) > 3
    return Figure(
        key="scatter",
        title="Boundary cells",
        caption=(
            f"Centres of the cells whose B bounds contain 0: green circles {sc.certified_name}, "
            f"red triangles undecided, dark-red crosses {sc.violation_name}; leaking regions are "
            "labelled R1, R2, … as in the table."
            + (f" Projection onto ({', '.join(cm.dims[:3])})." if projected else "")
        ),
        alt="3-D scatter plot of the boundary cells coloured and marked by decision.",
        data_uri=uri,
    )


def region_plane(sc: Scene, r: Region) -> Plane:
    """The plane of the region's two widest dimensions (relative), through its centre."""
    span = np.array([e[-1] - e[0] for e in sc.cm.edges])
    rel = (r.hi - r.lo) / span
    i, j = sorted(int(a) for a in np.argsort(-rel, kind="stable")[:2])
    fixed = {a: float(r.centre[a]) for a in range(len(sc.cm.dims)) if a not in (i, j)}
    return Plane(i, j, fixed)


def _centre_planes(sc: Scene) -> list[tuple[str, Plane]]:
    d = len(sc.cm.dims)
    mid = {a: 0.5 * float(sc.cm.edges[a][0] + sc.cm.edges[a][-1]) for a in range(d)}
    out = []
    for i, j in ((0, 1), (0, 2), (1, 2)):
        plane = Plane(i, j, {a: v for a, v in mid.items() if a not in (i, j)})
        out.append(("Domain centre", plane))
    return out


def slices_figure(sc: Scene) -> Figure:
    regions = sc.regions[:MAX_SLICES]
    if len(sc.regions) > MAX_SLICES:
        sc.note(f"Slices are drawn for the first {MAX_SLICES} of {len(sc.regions)} regions.")
    panels: list[tuple[str, Plane, int | None]] = [
        (f"R{r.id}", region_plane(sc, r), r.id) for r in regions
    ]
    if not panels:
        panels = [(t, p, None) for t, p in _centre_planes(sc)]
    cols = min(3, len(panels))
    rows = -(-len(panels) // cols)
    with styled():
        fig = new_figure(4.3 * cols + 0.5, 3.9 * rows)
        for k, (name, plane, rid) in enumerate(panels):
            ax = fig.add_subplot(rows, cols, k + 1)
            draw_codes(ax, sc, plane, alpha=0.55)
            draw_boxes(ax, sc, plane)
            if sc.b is not None:
                draw_zero_set(ax, sc, plane, sc.b)
            draw_regions(ax, sc, plane, only=rid)
            frame(ax, sc, plane, f"{name}: slice {fixed_text(sc, plane)}")
        uri = to_data_uri(fig)
    through = "each leaking region" if regions else "the domain centre (no leaking regions)"
    return Figure(
        key="slices",
        title="Slices",
        caption=(
            f"2-D slices through {through}: the cell decisions on the slice's layer of cells "
            f"(blue {sc.certified_name}, light red ▲ undecided, dark red × {sc.violation_name})"
            + (
                ", with B's zero level solid blue where certified and dashed red where leaking"
                if sc.b is not None
                else "; give the candidate to draw B's zero level"
            )
            + ". The cells are shaded translucently so that the sets and the level show through;"
            " white is outside {B ≥ 0}, pale green inside." + BOX_LEGEND
        ),
        alt="Two-dimensional slices through the leaking regions with cell decisions.",
        data_uri=uri,
    )
