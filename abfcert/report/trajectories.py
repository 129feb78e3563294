"""Closed-loop trajectories against the barrier (paper Figs. 4a and 4c).

Trajectories are drawn in the barrier's dimensions: over B's zero level (2-D) or among the
boundary cells (3-D and up, first three dimensions). With the candidate, each trajectory's
recorded states are also classified by the sign of B at them — float64 evaluation at
recorded points, a description of the data, not a bound.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abfcert.report.cellmap import CERTIFIED, LEAKING
from abfcert.report.drawing import Scene, draw_codes, draw_regions, draw_zero_set, frame
from abfcert.report.field import Plane
from abfcert.report.plotting import (
    DARK_RED,
    GREEN,
    RED,
    Figure,
    new_figure,
    styled,
    to_data_uri,
)
from abfcert.schema.candidate import Trajectory

MAX_DRAWN = 200
MAX_POINTS_EACH = 2000
PURPLE = "#8e44ad"
KNOWN = {
    "neural": (GREEN, "o", "-"),
    "stanley": (RED, "s", "--"),
    "mpc": (PURPLE, "D", "-."),
}
OTHERS = (("#ff7f0e", "v", ":"), ("#17becf", "P", "-"), ("#7f7f7f", "*", "--"))


@dataclass(frozen=True)
class TrajectoryRow:
    controller: str
    trajectories: int
    points: int
    outside_domain: int
    negative_b: int | None  # points with B < 0 (None without the candidate)


def controller_style(name: str, others: dict[str, tuple[str, str, str]]) -> tuple[str, str, str]:
    """Colour, marker and line style of a controller (fixed for the known names)."""
    key = name.strip().lower()
    if key in KNOWN:
        return KNOWN[key]
    if key not in others:
        others[key] = OTHERS[len(others) % len(OTHERS)]
    return others[key]


def usable(
    trajs: list[Trajectory], dims: tuple[str, ...]
) -> tuple[list[np.ndarray], list[str], int]:
    """Points over the barrier's dims (in order), their controllers, how many were skipped."""
    pts, names, skipped = [], [], 0
    for t in trajs:
        if not all(d in t.dims for d in dims):
            skipped += 1
            continue
        cols = [t.dims.index(d) for d in dims]
        pts.append(np.asarray(t.points, dtype=np.float64)[:, cols])
        names.append(t.controller)
    return pts, names, skipped


def rows(sc: Scene, pts: list[np.ndarray], names: list[str]) -> list[TrajectoryRow]:
    by: dict[str, list[np.ndarray]] = {}
    for p, n in zip(pts, names, strict=True):
        by.setdefault(n, []).append(p)
    out = []
    lo = np.array([e[0] for e in sc.cm.edges])
    hi = np.array([e[-1] for e in sc.cm.edges])
    for name, group in by.items():
        allp = np.concatenate(group)
        outside = int((~np.all((allp >= lo) & (allp <= hi), axis=1)).sum())
        neg = None if sc.b is None else int((sc.b(allp) < 0).sum())
        out.append(TrajectoryRow(name, len(group), int(allp.shape[0]), outside, neg))
    return out


def _thin(p: np.ndarray) -> np.ndarray:
    if p.shape[0] <= MAX_POINTS_EACH:
        return p
    step = -(-p.shape[0] // MAX_POINTS_EACH)
    return np.concatenate([p[::step], p[-1:]])


def trajectory_figure(sc: Scene, pts: list[np.ndarray], names: list[str]) -> Figure:
    d = len(sc.cm.dims)
    if len(pts) > MAX_DRAWN:
        sc.note(f"The trajectory figure draws {MAX_DRAWN} of {len(pts)} trajectories.")
    if any(p.shape[0] > MAX_POINTS_EACH for p in pts):
        sc.note(f"Trajectories with more than {MAX_POINTS_EACH:,} states are drawn thinned.")
    others: dict[str, tuple[str, str, str]] = {}
    seen: set[str] = set()
    with styled():
        fig = new_figure(9.6, 6.2, right=2.6)
        if d == 2:
            ax = fig.add_subplot(1, 1, 1)
            plane = Plane(0, 1, {})
            draw_codes(ax, sc, plane, alpha=0.25)
            if sc.b is not None:
                draw_zero_set(ax, sc, plane, sc.b)
            draw_regions(ax, sc, plane)
        else:
            ax = fig.add_subplot(1, 1, 1, projection="3d")
            for codes, colour, alpha in (((CERTIFIED,), GREEN, 0.06), (LEAKING, DARK_RED, 0.5)):
                idx = sc.cm.cells_with(codes)
                if idx.size:
                    c = sc.cm.centres(idx[:: max(1, idx.size // 5000)])
                    ax.scatter(
                        c[:, 0],
                        c[:, 1],
                        c[:, 2],
                        s=3,
                        c=colour,
                        alpha=alpha,
                        depthshade=False,
                        rasterized=True,
                    )
        for p, name in list(zip(pts, names, strict=True))[:MAX_DRAWN]:
            colour, marker, ls = controller_style(name, others)
            q = _thin(p)
            label = None if name in seen else (name if len(name) <= 28 else name[:27] + "…")
            seen.add(name)
            coords = [q[:, a] for a in range(min(d, 3))]
            every = max(1, q.shape[0] // 8)
            ax.plot(
                *coords,
                color=colour,
                linestyle=ls,
                marker=marker,
                markevery=every,
                markersize=4,
                linewidth=1.1,
                label=label,
            )
            ax.plot(
                *[c[:1] for c in coords],
                marker="o",
                color=colour,
                markersize=6,
                markerfacecolor="white",
                linestyle="none",
            )
        if d == 2:
            frame(ax, sc, Plane(0, 1, {}), "Closed-loop trajectories and the barrier")
        else:
            ax.set_xlabel(sc.labels[0])
            ax.set_ylabel(sc.labels[1])
            ax.set_zlabel(sc.labels[2])  # type: ignore[attr-defined]
            ax.set_title("Closed-loop trajectories and the boundary cells")
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False)
        uri = to_data_uri(fig)
    return Figure(
        key="trajectories",
        title="Closed-loop trajectories",
        caption=(
            "Recorded closed-loop trajectories of each controller (open circle: start; line style "
            "and marker distinguish controllers) "
            + (
                "over B's zero level (solid blue certified, dashed red leaking)."
                if d == 2 and sc.b is not None
                else "against the certificate's cells."
            )
        ),
        alt="Trajectories of the controllers drawn against the barrier.",
        data_uri=uri,
    )


__all__ = ["TrajectoryRow", "controller_style", "rows", "trajectory_figure", "usable"]
