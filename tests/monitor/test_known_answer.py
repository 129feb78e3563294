"""A known answer: the drift system's first-danger times in closed form.

In ``drift`` (:mod:`tests.monitor.systems`) a state keeps its y and moves right at a speed in
[0.4, 0.6], so the earliest any disturbance can make it touch a dangerous cell is
``T = (x_D − x)/0.6`` with x_D the left edge of the first dangerous cell to its right in its
row (both rows on a shared edge). Every reading must promise less (``s·Δt < T``), and — so that
a monitor that says "alert" everywhere fails too — not much less. A reading is a property of
the (closed) cell, so the yardstick is the cell's own first-danger time: 0 if it touches a
dangerous cell, else the time from its right edge to the first dangerous cell to the right in
the rows it touches; propagation over sub-cells advances a whole number of sub-cells per
period, up to about 1.5× the true speed.
"""

from __future__ import annotations

import numpy as np

from tests.monitor.conftest import Built
from tests.monitor.replay import starts

SPEED = 0.6


def first_danger_time(mon: object, pts: np.ndarray) -> np.ndarray:
    from abfcert.monitor import Monitor

    assert isinstance(mon, Monitor)
    g = mon.grid
    danger = mon.levels == 0
    ex, ey = g.edges
    out = np.full(pts.shape[0], np.inf)
    for i, (x, y) in enumerate(pts):
        rows = np.flatnonzero((ey[:-1] <= y) & (ey[1:] >= y))
        for r in rows:
            cols = np.flatnonzero(danger[:, r] & (ex[1:] >= x))
            if cols.size:
                out[i] = min(out[i], (max(ex[cols[0]], x) - x) / SPEED)
    return out


def test_readings_are_below_the_exact_first_danger_time(drift: Built) -> None:
    mon = drift.open()
    pts = starts(mon, 3000, np.random.default_rng(7))
    t = first_danger_time(mon, pts)
    s = mon.check_many(pts).steps.astype(float)
    assert np.isfinite(t).all()
    assert (s * mon.dt < t).all()


def cell_first_danger_time(mon: object) -> np.ndarray:
    """Per cell of the monitor's grid (shape (nx, ny)), the earliest time any of its states
    can touch a dangerous cell (infinite for dangerous cells themselves: not asked)."""
    from abfcert.monitor import Monitor

    assert isinstance(mon, Monitor)
    danger = mon.levels == 0
    nx, ny = danger.shape
    ex = mon.grid.edges[0]
    out = np.full((nx, ny), np.inf)
    for j in range(ny):
        rows = danger[:, max(j - 1, 0) : j + 2].any(axis=1)  # the rows the cell touches
        for i in range(nx):
            if danger[i, j]:
                continue
            near = rows[max(i - 1, 0) : i + 2].any()
            right = np.flatnonzero(rows[i + 1 :])
            if near:
                out[i, j] = 0.0
            elif right.size:
                out[i, j] = (ex[i + 1 + right[0]] - ex[i + 1]) / SPEED
    return out


def test_readings_are_not_much_below_it(drift: Built) -> None:
    mon = drift.open()
    t = cell_first_danger_time(mon)
    asked = np.isfinite(t)
    steps = np.where(mon.levels == 0, 0, np.minimum(mon.levels.astype(int) - 1, mon.steps))
    promised = np.minimum(np.floor(t[asked] / (1.5 * mon.dt)) - 1, mon.steps)
    assert (steps[asked] >= promised).all()
    assert (steps[asked] == mon.steps).mean() > 0.2  # a good share is safe for the horizon
