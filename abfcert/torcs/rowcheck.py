"""Measurements of the TORCS row's estimate against the simulator (no training).

* :func:`query_distances`: how far each answer's start is from its query, in the checker's
  own metric (max over dimensions of ``|s − q| / w``, ``w`` the domain's widths for the
  barrier's dimensions and 1 for hidden ones) — 0 for exact (state-reset) answers up to
  TORCS's float32 read-back;
* :func:`simulator_exits`: consistency in the simulator. Each held-out recovery (the policy
  alone after a burst) that starts inside {B ≥ 0} is followed step by step; an exit is a
  step from B ≥ 0 to B < 0, located at the linear interpolation's B = 0 point, and matched to
  the grid cell there: the estimate claims L_f B > 0 on the certified cells, so an exit
  through one of them contradicts it (the estimate is not a proof: such exits are counted,
  not excluded).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from abfcert.check.grid import Grid
from abfcert.check.status import CERTIFIED
from abfcert.learn.instance import Instance
from abfcert.learn.quickcheck import barrier_screen
from abfcert.torcs.perturbed import Recording


def query_distances(candidate: bytes, transitions: bytes) -> np.ndarray:
    """Per answered query, the checker's distance between the answer's start and the query."""
    from abfcert.check.sampled import _answers, _boundary_cells, _load, _queries

    inp = _load(candidate, transitions)
    c = inp.cand
    grid = Grid.build(c.domain.lo, c.domain.hi, c.grid.cells)
    _, q_states, _, _ = _queries(inp.problem, grid, _boundary_cells(inp.problem, grid)[0])
    dist = _answers(inp, q_states)[2]
    return dist[np.isfinite(dist)]  # type: ignore[no-any-return]


def cell_of(grid: Grid, obs: np.ndarray) -> np.ndarray:
    """Flat index of the grid cell containing each row of ``obs`` (clipped to the grid)."""
    idx = [
        np.clip(np.searchsorted(e, obs[:, i], side="right") - 1, 0, e.size - 2)
        for i, e in enumerate(grid.edges)
    ]
    return np.ravel_multi_index(tuple(idx), grid.shape)  # type: ignore[no-any-return]


def simulator_exits(
    candidate: dict[str, Any],
    status: np.ndarray,
    holdout: Recording,
    instance: Instance,
    limit: int | None = None,
) -> dict[str, Any]:
    """Exits from {B ≥ 0} of the held-out recoveries that start inside it (module doc);
    ``status`` the per-cell statuses of the estimate (a CheckResult's ``cells.status``)."""
    grid = Grid.build(
        candidate["domain"]["lo"], candidate["domain"]["hi"], candidate["grid"]["cells"]
    )
    segs = holdout.segments()[:limit]
    started = exits = through_certified = 0
    crossings: list[dict[str, Any]] = []
    for k, seg in enumerate(segs):
        obs = instance.observe(np.vstack([holdout.state[seg], holdout.next_state[seg[-1:]]]))
        b, _ = barrier_screen(candidate["barrier"], obs)
        if b[0] < 0:
            continue
        started += 1
        out = np.flatnonzero((b[:-1] >= 0) & (b[1:] < 0))
        if out.size == 0:
            continue
        exits += 1
        j = int(out[0])
        s = b[j] / (b[j] - b[j + 1])
        point = obs[j] + s * (obs[j + 1] - obs[j])
        cell = int(cell_of(grid, point[None, :])[0])
        certified = bool(status[cell] == CERTIFIED)
        through_certified += certified
        if len(crossings) < 50:
            crossings.append(
                {
                    "segment": k,
                    "step": j,
                    "point": [float(v) for v in point],
                    "cell": cell,
                    "certified_cell": certified,
                }
            )
    return {
        "recoveries": len(segs),
        "started_inside": started,
        "exits": exits,
        "exits_through_uncertified_cells": exits - through_certified,
        "exits_through_certified_cells": through_certified,
        "crossings": crossings,
    }
