"""The monitor's figures from its levels (paper Fig. 3d and level maps on slices).

Panel (a), the paper's Fig. 3d: on a plane through the domain (for 3-D domains the first two
dimensions, the others through the largest leaking region's centre, or the initial set's when
there is no leak), B's zero level (blue certified, red
dashed leaking, as elsewhere in the report) and one level set *inside* the safe region,
``B = c`` with c = 0.15 × B's largest sampled value on the plane (near the boundary, where the
answer is interesting; the paper draws B = 0.15), coloured by the monitor:
green where its cell is safe for the whole horizon, orange where danger (a leak, an outside
cell, the domain's edge) may be reached within it, dark red in a dangerous cell. The curve is
a float64 picture of B; the colours are looked up in the monitor's levels at each segment's
midpoint, never recomputed. Without the candidate, B is not known and panel (a) is omitted.

The other panels are the level maps on slices through the same point (for 3-D domains, one per
pair of the first three dimensions): per sub-cell of the monitor's grid, the steps of
guaranteed safety (0 … N), white outside ``{B ≥ 0}``, dark red on leaking cells.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import contourpy
import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure as MplFigure
from matplotlib.patches import Patch

from abfcert.report.cellmap import LEAKING
from abfcert.report.drawing import Scene, draw_zero_set, fixed_text, frame
from abfcert.report.field import Plane, sample
from abfcert.report.plotting import DARK_RED, GREEN, WHITE, Figure, new_figure, styled, to_data_uri

if TYPE_CHECKING:
    from abfcert.report.monitor import MonitorView

ORANGE = "#f5a623"
INNER_LEVEL = 0.15


def _index(edges: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The cell along one axis holding each coordinate (−1 outside)."""
    k = np.searchsorted(edges[1:-1], x, side="left")
    return np.where((x < edges[0]) | (x > edges[-1]) | ~np.isfinite(x), -1, k)


def lookup(mon: MonitorView, pts: np.ndarray) -> np.ndarray:
    """The monitor's level of the sub-cell holding each point (−1 outside the grid)."""
    assert mon.levels is not None and mon.edges is not None
    ks = [_index(e, pts[:, a]) for a, e in enumerate(mon.edges)]
    ok = np.all(np.stack(ks) >= 0, axis=0)
    out = np.full(pts.shape[0], -1, dtype=np.int64)
    if ok.any():
        out[ok] = mon.levels[tuple(k[ok] for k in ks)]
    return out


def _layer(mon: MonitorView, plane: Plane) -> np.ndarray:
    """Levels on the layer of sub-cells through the plane, shape (n_i, n_j)."""
    assert mon.levels is not None and mon.edges is not None and mon.refine is not None
    sel: list[int | slice] = []
    for a in range(mon.levels.ndim):
        if a in (plane.i, plane.j):
            sel.append(slice(None))
        else:
            sel.append(max(int(_index(mon.edges[a], np.array([plane.fixed[a]]))[0]), 0))
    lv = mon.levels[tuple(sel)]
    return lv if plane.i < plane.j else lv.T


def _codes(sc: Scene, mon: MonitorView, plane: Plane) -> np.ndarray:
    """The certificate's code of each sub-cell of the layer (upsampled)."""
    assert mon.refine is not None
    codes = sc.cm.plane(plane.i, plane.j, plane.fixed)
    return np.repeat(np.repeat(codes, mon.refine[plane.i], axis=0), mon.refine[plane.j], axis=1)


def level_map(ax: Axes, sc: Scene, mon: MonitorView, plane: Plane) -> object:
    """Guaranteed safe steps on the layer of sub-cells through ``plane``."""
    assert mon.edges is not None
    lv = _layer(mon, plane)
    n = mon.horizon_steps
    steps = np.where(lv == 0, np.nan, np.minimum(lv.astype(float) - 1.0, n))
    codes = _codes(sc, mon, plane)
    leak = np.isin(codes, LEAKING)
    ei, ej = mon.edges[plane.i], mon.edges[plane.j]
    img = ax.pcolormesh(
        ei, ej, steps.T, cmap="RdYlGn", vmin=0, vmax=n, shading="flat", rasterized=True
    )
    if leak.any():
        ax.pcolormesh(
            ei,
            ej,
            np.where(leak, 1.0, np.nan).T,
            cmap=ListedColormap([DARK_RED]),
            shading="flat",
            rasterized=True,
        )
    ax.set_facecolor(WHITE)
    if sc.b is not None:
        draw_zero_set(ax, sc, plane, sc.b)
    frame(ax, sc, plane, f"Safe steps {fixed_text(sc, plane)}".strip())
    return img


def _inner_level(sc: Scene, plane: Plane) -> tuple[float, list[np.ndarray]]:
    assert sc.b is not None
    s = sample(sc.b, sc.cm, plane, (320, 320))
    c = INNER_LEVEL * float(np.nanmax(s.z))
    gen = contourpy.contour_generator(s.x, s.y, s.z, line_type=contourpy.LineType.Separate)
    return c, [np.asarray(line) for line in gen.lines(c) if len(line) >= 2]


def fig3d(ax: Axes, sc: Scene, mon: MonitorView, plane: Plane) -> float:
    """Panel (a): the zero level and an inner level set coloured by the monitor."""
    assert sc.b is not None
    draw_zero_set(ax, sc, plane, sc.b)
    c, lines = _inner_level(sc, plane)
    d = len(sc.cm.dims)
    n = mon.horizon_steps
    for line in lines:
        mid = 0.5 * (line[:-1] + line[1:])
        lv = lookup(mon, plane.points(mid[:, 0], mid[:, 1], d))
        colour = np.where(lv > n, 0, np.where(lv >= 1, 1, 2))
        for k, col in enumerate((GREEN, ORANGE, DARK_RED)):
            seg = np.flatnonzero(colour == k)
            if seg.size:
                xs = np.stack([line[seg, 0], line[seg + 1, 0], np.full(seg.size, np.nan)], 1)
                ys = np.stack([line[seg, 1], line[seg + 1, 1], np.full(seg.size, np.nan)], 1)
                ax.plot(xs.ravel(), ys.ravel(), color=col, linewidth=3.2, solid_capstyle="butt")
    frame(ax, sc, plane, f"(a) level set B = {c:.3g} {fixed_text(sc, plane)}".strip())
    ax.legend(
        handles=[
            Patch(facecolor=GREEN, label=f"safe for {n} steps"),
            Patch(facecolor=ORANGE, label=f"may reach danger within {n}"),
            Patch(facecolor=DARK_RED, label="in a dangerous cell"),
        ],
        loc="lower left",
        framealpha=0.9,
    )
    return c


def _planes(sc: Scene, centre: dict[int, float]) -> list[Plane]:
    d = len(sc.cm.dims)
    if d == 2:
        return [Plane(0, 1, {})]
    pairs = [(0, 1), (0, 2), (1, 2)]
    return [Plane(i, j, {a: centre[a] for a in range(d) if a not in (i, j)}) for i, j in pairs]


def _centre(sc: Scene) -> dict[int, float]:
    d = len(sc.cm.dims)
    if sc.initial:
        lo, hi = sc.initial[0]
        return {a: 0.5 * float(lo[a] + hi[a]) for a in range(d)}
    return {a: 0.5 * float(sc.cm.edges[a][0] + sc.cm.edges[a][-1]) for a in range(d)}


def levels_figure(sc: Scene, mon: MonitorView) -> Figure:
    """Panel (a) (with the candidate) and the level maps (see the module doc)."""
    d = len(sc.cm.dims)
    at = {a: float(sc.regions[0].centre[a]) for a in range(d)} if sc.regions else _centre(sc)
    planes = _planes(sc, at)
    panels = (1 if sc.b is not None else 0) + len(planes)
    cols = 2
    rows = -(-panels // cols)
    horizon = f"{mon.horizon_steps} steps" + (
        f" ({mon.horizon_steps * mon.dt:g} s)" if mon.dt else ""
    )
    c = None
    with styled():
        fig: MplFigure = new_figure(11.0, 4.6 * rows, right=1.3, wspace=0.3)
        k = 1
        if sc.b is not None:
            ax = fig.add_subplot(rows, cols, k)
            c = fig3d(ax, sc, mon, planes[0])
            k += 1
        img = None
        for plane in planes:
            ax = fig.add_subplot(rows, cols, k)
            img = level_map(ax, sc, mon, plane)
            k += 1
        if img is not None:
            bar = fig.colorbar(img, ax=fig.axes, shrink=0.6, pad=0.02)  # type: ignore[arg-type]
            bar.set_label(f"guaranteed safe steps ({mon.horizon_steps} = the whole horizon)")
        uri = to_data_uri(fig)
    inner = (
        f"(a) The paper's Fig. 3d: on the level set B = {c:.3g} inside the safe region, green "
        f"where the monitor guarantees {horizon} without danger, orange where danger may be "
        "reached within that time, under every disturbance in its box. "
        if c is not None
        else "Give the candidate to draw the level set of B (the paper's Fig. 3d). "
    )
    return Figure(
        key="monitor",
        title="Safety monitor",
        caption=(
            inner + "The maps show, per sub-cell of the monitor's grid, the steps of "
            "guaranteed safety (white: outside {B ≥ 0}; dark red: leaking cells; the zero "
            "level of B is drawn where the candidate was given)."
        ),
        alt="The monitor's level set of B coloured by reachability of danger, and maps of "
        "guaranteed safe steps on slices.",
        data_uri=uri,
    )


__all__ = ["levels_figure", "lookup"]
