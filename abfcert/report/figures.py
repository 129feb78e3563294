"""Which figures a report carries, by the domain's dimension and the data at hand."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from abfcert.report.drawing import Scene
from abfcert.report.figures1d import line_figure
from abfcert.report.figures2d import barrier_figure, cell_map_figure
from abfcert.report.figures3d import scatter_figure, slices_figure
from abfcert.report.histogram import histogram_figure
from abfcert.report.plotting import Figure
from abfcert.schema.certificate import Predicate


def barrier_figures(sc: Scene, trajectories: Sequence[np.ndarray] = ()) -> list[Figure]:
    """1-D: graph and strip; 2-D: surface and contour (with B, and the recorded trajectories
    over the level sets, paper Fig. 4b), cell map; 3-D+: scatter, slices."""
    d = len(sc.cm.dims)
    if d == 1:
        return [line_figure(sc)]
    if d == 2:
        figs = [barrier_figure(sc, sc.b, trajectories)] if sc.b is not None else []
        return [*figs, cell_map_figure(sc)]
    return [scatter_figure(sc), slices_figure(sc)]


def lie_figure(pred: Predicate) -> Figure | None:
    return histogram_figure(
        pred.lie_histogram,
        pred.settings.tau,
        boundary=pred.counts.boundary,
        estimated=pred.settings.mode == "sampled",
    )
