"""Drawing primitives shared by the barrier figures: cell codes, the zero set, boxes, labels.

Every colour has a second channel for readers without colour: the certified zero level is a
solid line, the leaking one dashed; violating cells carry ``x`` markers, undecided cells
``^`` markers; leaking regions are outlined and labelled ``R<id>`` as in the regions table.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.patches import Patch, Rectangle

from abfcert.report.cellmap import (
    CERTIFIED,
    INSIDE,
    OUTSIDE,
    UNDECIDED,
    VIOLATION,
    CellMap,
    block_max,
    coarse_edges,
)
from abfcert.report.field import Evaluator, Plane, classified_zero_set, nan_joined, sample
from abfcert.report.fmt import label
from abfcert.report.plotting import BLUE, DARK_RED, GREEN, GREY, PALE_GREEN, RED, WHITE

LIGHT_RED = "#f08a8a"
CODE_COLOURS = (WHITE, PALE_GREEN, BLUE, LIGHT_RED, DARK_RED)
_CODE_NAMES = (
    "outside (B < 0)",
    "inside (B > 0)",
    "certified boundary",
    "undecided boundary",
    "proven violation",
)
MAX_MAP_SIDE = 400
MAX_MARKERS = 4000
ZERO_STYLE = {
    "certified": {"color": BLUE, "linestyle": "-", "linewidth": 2.0, "label": "B = 0, certified"},
    "leaking": {
        "color": RED,
        "linestyle": "--",
        "linewidth": 2.6,
        "label": "B = 0, leaking (not certified)",
    },
    "unresolved": {
        "color": GREY,
        "linestyle": ":",
        "linewidth": 1.6,
        "label": "B = 0, outside boundary cells (plot resolution)",
    },
}


@dataclass(frozen=True)
class Region:
    """A leaking region as drawn: its number, box over all dims and whether it is proven."""

    id: int
    lo: np.ndarray
    hi: np.ndarray
    proven: bool

    @property
    def centre(self) -> np.ndarray:
        return np.asarray(0.5 * (self.lo + self.hi))


@dataclass
class Scene:
    """What the barrier figures draw from: the certificate's cells, optionally B and the boxes."""

    cm: CellMap
    units: tuple[str, ...]
    regions: tuple[Region, ...]
    sampled: bool = False
    b: Evaluator | None = None
    unsafe: tuple[tuple[np.ndarray, np.ndarray], ...] = ()
    initial: tuple[tuple[np.ndarray, np.ndarray], ...] = ()
    notes: list[str] = field(default_factory=list)

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(label(d, u) for d, u in zip(self.cm.dims, self.units, strict=True))

    @property
    def certified_name(self) -> str:
        return "certified (estimated)" if self.sampled else "certified"

    @property
    def violation_name(self) -> str:
        """What code 4 is called: the sampled mode proves nothing, not even a violation."""
        return "violation (estimated)" if self.sampled else "proven violation"

    def note(self, text: str) -> None:
        if text not in self.notes:
            self.notes.append(text)


def resolution(n_cells: int) -> int:
    """Samples per plotting axis: a few per cell, bounded both ways."""
    return int(np.clip(4 * n_cells, 160, 480))


def draw_codes(ax: Axes, sc: Scene, plane: Plane, *, alpha: float = 1.0) -> None:
    """The cell codes on the plane (downsampled to the most severe code per block)."""
    codes = sc.cm.plane(plane.i, plane.j, plane.fixed)
    small, k = block_max(codes, MAX_MAP_SIDE)
    ei = coarse_edges(sc.cm.edges[plane.i], k)
    ej = coarse_edges(sc.cm.edges[plane.j], k)
    if k > 1:
        sc.note(
            f"Cell maps are downsampled {k}×{k}: each drawn block shows the most severe "
            "decision among its cells (a leak is never hidden)."
        )
    cmap = ListedColormap(list(CODE_COLOURS))
    norm = BoundaryNorm(np.arange(-0.5, 5.5), cmap.N)
    ax.pcolormesh(
        ei, ej, small.T, cmap=cmap, norm=norm, alpha=alpha, shading="flat", rasterized=True
    )
    ci, cj = 0.5 * (ei[:-1] + ei[1:]), 0.5 * (ej[:-1] + ej[1:])
    for code, marker, colour in ((VIOLATION, "x", "white"), (UNDECIDED, "^", DARK_RED)):
        ii, jj = np.nonzero(small == code)
        if ii.size == 0:
            continue
        if ii.size > MAX_MARKERS:
            step = -(-ii.size // MAX_MARKERS)
            ii, jj = ii[::step], jj[::step]
            sc.note(f"Markers on cells are thinned to at most {MAX_MARKERS:,} per kind.")
        ax.scatter(ci[ii], cj[jj], marker=marker, s=10, c=colour, linewidths=0.7, zorder=3)


def code_names(sc: Scene) -> tuple[str, ...]:
    return (*_CODE_NAMES[:2], f"{sc.certified_name} boundary", _CODE_NAMES[3], sc.violation_name)


def code_legend(ax: Axes, sc: Scene, present: set[int]) -> None:
    names = code_names(sc)
    handles = [
        Patch(facecolor=CODE_COLOURS[c], edgecolor="black", linewidth=0.5, label=names[c])
        for c in (OUTSIDE, INSIDE, CERTIFIED, UNDECIDED, VIOLATION)
        if c in present
    ]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)


def draw_zero_set(ax: Axes, sc: Scene, plane: Plane, b: Evaluator) -> set[str]:
    """The classified zero-level set of B on the plane; returns the classes drawn."""
    n = (resolution(sc.cm.shape[plane.i]), resolution(sc.cm.shape[plane.j]))
    groups = classified_zero_set(sample(b, sc.cm, plane, n), sc.cm, plane)
    drawn = set()
    for name in ("unresolved", "certified", "leaking"):
        xy = nan_joined(groups[name])
        if xy.size:
            ax.plot(xy[:, 0], xy[:, 1], zorder=4, **ZERO_STYLE[name])  # type: ignore[arg-type]
            drawn.add(name)
    return drawn


def _rect(ax: Axes, lo: np.ndarray, hi: np.ndarray, plane: Plane, **kw: object) -> None:
    i, j = plane.i, plane.j
    ax.add_patch(Rectangle((lo[i], lo[j]), hi[i] - lo[i], hi[j] - lo[j], **kw))  # type: ignore[arg-type]


def _meets(lo: np.ndarray, hi: np.ndarray, plane: Plane) -> bool:
    return all(lo[a] <= v <= hi[a] for a, v in plane.fixed.items())


BOX_LEGEND = (
    " Hatched boxes (////) are the unsafe set, dotted green boxes the initial set; "
    "outlined boxes numbered R1, R2, … are the leaking regions."
)
"""What the marks drawn by :func:`draw_boxes` and :func:`draw_regions` mean (for captions)."""


def draw_boxes(ax: Axes, sc: Scene, plane: Plane) -> None:
    """The candidate's unsafe (hatched) and initial (dotted green) boxes that meet the plane."""
    for k, (lo, hi) in enumerate(sc.unsafe):
        if _meets(lo, hi, plane):
            _rect(
                ax,
                lo,
                hi,
                plane,
                fill=False,
                hatch="////",
                edgecolor="black",
                linewidth=0.8,
                label="unsafe set" if k == 0 else None,
                zorder=2,
            )
    for k, (lo, hi) in enumerate(sc.initial):
        if _meets(lo, hi, plane):
            _rect(
                ax,
                lo,
                hi,
                plane,
                fill=False,
                linestyle=":",
                edgecolor=GREEN,
                linewidth=1.6,
                label="initial set" if k == 0 else None,
                zorder=2,
            )


def draw_regions(ax: Axes, sc: Scene, plane: Plane, only: int | None = None) -> None:
    """Outline and number the leaking regions that meet the plane."""
    for r in sc.regions:
        if (only is not None and r.id != only) or not _meets(r.lo, r.hi, plane):
            continue
        _rect(
            ax,
            r.lo,
            r.hi,
            plane,
            fill=False,
            linestyle="-.",
            edgecolor="black",
            linewidth=1.0,
            zorder=5,
        )
        ax.annotate(
            f"R{r.id}",
            (r.hi[plane.i], r.hi[plane.j]),
            fontsize=8,
            fontweight="bold",
            zorder=6,
            bbox={
                "boxstyle": "round,pad=0.15",
                "facecolor": "white",
                "edgecolor": "black",
                "linewidth": 0.5,
            },
        )


def frame(ax: Axes, sc: Scene, plane: Plane, title: str) -> None:
    ax.set_xlim(sc.cm.edges[plane.i][0], sc.cm.edges[plane.i][-1])
    ax.set_ylim(sc.cm.edges[plane.j][0], sc.cm.edges[plane.j][-1])
    ax.set_xlabel(sc.labels[plane.i])
    ax.set_ylabel(sc.labels[plane.j])
    ax.set_title(title)


def fixed_text(sc: Scene, plane: Plane) -> str:
    """``at z = 0.1 m`` for the fixed coordinates of a slice."""
    if not plane.fixed:
        return ""
    parts = []
    for a, v in sorted(plane.fixed.items()):
        unit = f" {sc.units[a]}" if sc.units[a] else ""
        parts.append(f"{sc.cm.dims[a]} = {v:.4g}{unit}")
    return "at " + ", ".join(parts)
