"""The safety monitor section (paper Fig. 3d): cells that may reach a leaking region.

The monitor's result comes in as :class:`MonitorView`, one flag per base cell of the
certificate's grid (C order): ``True`` where the monitor could not exclude reaching a leaking
region within ``horizon_steps`` steps under the worst disturbance; a monitor file
(:func:`abfcert.monitor.view.monitor_view`) also brings its per-sub-cell ``levels`` on its own
grid (``edges``, each certificate cell split ``refine`` times), drawn by
:mod:`abfcert.report.monitor_maps`, its claim and a few numbers. The report draws them; it
does not recompute them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.patches import Patch

from abfcert.errors import InputError
from abfcert.report.cellmap import OUTSIDE, block_max, coarse_edges
from abfcert.report.drawing import MAX_MAP_SIDE, Scene, frame
from abfcert.report.field import Plane
from abfcert.report.plotting import (
    DARK_RED,
    GREEN,
    PALE_GREEN,
    WHITE,
    Figure,
    new_figure,
    styled,
    to_data_uri,
)


@dataclass(frozen=True)
class MonitorView:
    """A monitor result over the certificate's grid (see the module doc)."""

    horizon_steps: int
    flagged: np.ndarray
    dt: float | None = None
    description: str = ""
    levels: np.ndarray | None = None  # per sub-cell of the monitor's grid, shaped
    edges: tuple[np.ndarray, ...] | None = None  # the monitor grid's edges
    refine: tuple[int, ...] | None = None  # sub-cells per certificate cell and dimension
    claim: str = ""
    rows: tuple[tuple[str, str], ...] = ()

    def codes(self, status: np.ndarray) -> np.ndarray:
        """0 outside {B ≥ 0}, 1 cannot reach a leak within the horizon, 2 flagged."""
        flagged = np.asarray(self.flagged, dtype=bool)
        if flagged.size != status.size:
            raise InputError(
                f"the monitor has {flagged.size} cells, the certificate's grid {status.size}",
                field="monitor",
            )
        out = np.where(status.ravel() == OUTSIDE, 0, 1).astype(np.uint8)
        out[flagged.ravel()] = 2
        return out.reshape(status.shape)


def monitor_figure(sc: Scene, mon: MonitorView) -> Figure:
    codes = mon.codes(sc.cm.status)
    if mon.levels is not None and len(sc.cm.dims) >= 2:
        from abfcert.report.monitor_maps import levels_figure

        return levels_figure(sc, mon)
    horizon = f"{mon.horizon_steps} steps" + (
        f" ({mon.horizon_steps * mon.dt:g} s)" if mon.dt else ""
    )
    with styled():
        fig = new_figure(9.6, 5.6, right=2.8)
        if len(sc.cm.dims) == 2:
            ax = fig.add_subplot(1, 1, 1)
            small, k = block_max(codes, MAX_MAP_SIDE)
            ei, ej = coarse_edges(sc.cm.edges[0], k), coarse_edges(sc.cm.edges[1], k)
            ax.pcolormesh(
                ei,
                ej,
                small.T,
                cmap=ListedColormap([WHITE, PALE_GREEN, "#f5b041"]),
                vmin=-0.5,
                vmax=2.5,
                shading="flat",
                rasterized=True,
            )
            ii, jj = np.nonzero(small == 2)
            ci, cj = 0.5 * (ei[:-1] + ei[1:]), 0.5 * (ej[:-1] + ej[1:])
            step = max(1, ii.size // 4000)
            ax.scatter(ci[ii[::step]], cj[jj[::step]], marker="x", s=8, c=DARK_RED, linewidths=0.6)
            frame(ax, sc, Plane(0, 1, {}), f"Monitor: cells that may reach a leak within {horizon}")
            ax.legend(
                handles=[
                    Patch(
                        facecolor=PALE_GREEN,
                        edgecolor="black",
                        label="cannot reach a leak\nwithin the horizon",
                    ),
                    Patch(
                        facecolor="#f5b041",
                        edgecolor="black",
                        label="may reach a leak\n(× markers)",
                    ),
                ],
                loc="upper left",
                bbox_to_anchor=(1.01, 1.0),
                frameon=False,
            )
        else:
            ax = fig.add_subplot(1, 1, 1, projection="3d")
            for code, colour, marker, name in (
                (1, GREEN, "o", "cannot reach"),
                (2, DARK_RED, "x", "may reach"),
            ):
                idx = np.flatnonzero(codes.ravel() == code)
                if idx.size:
                    c = sc.cm.centres(idx[:: max(1, idx.size // 10_000)])
                    ax.scatter(
                        c[:, 0],
                        c[:, 1],
                        c[:, 2],
                        s=4 if code == 1 else 12,
                        c=colour,
                        marker=marker,
                        alpha=0.15 if code == 1 else 0.9,
                        depthshade=False,
                        rasterized=True,
                        label=f"{name} a leak within {horizon}",
                    )
            ax.set_xlabel(sc.labels[0])
            ax.set_ylabel(sc.labels[1])
            ax.set_zlabel(sc.labels[2])
            ax.set_title("Monitor: cells that may reach a leak")
            ax.legend(loc="upper left", frameon=False)
        uri = to_data_uri(fig)
    return Figure(
        key="monitor",
        title="Safety monitor",
        caption=(
            f"Cells of {{B ≥ 0}} from which the monitor could not exclude reaching a leaking "
            f"region within {horizon} under the worst disturbance (orange, × markers); pale "
            "green cells cannot reach one within that time."
        ),
        alt="Map of the cells the safety monitor flags.",
        data_uri=uri,
    )
