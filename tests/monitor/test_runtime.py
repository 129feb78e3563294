"""Runtime readings: O(1) lookups that agree between ``check`` and ``check_many``, and every
state outside the certified part of the grid, or not finite, is an alert."""

from __future__ import annotations

import numpy as np
import pytest

from abfcert.errors import InputError
from abfcert.monitor import Monitor
from abfcert.monitor.runtime import DANGEROUS, MAY_REACH, NOT_FINITE, OUTSIDE_GRID, SAFE
from tests.monitor.conftest import Built


def _points(mon: Monitor, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo, hi = mon.grid.edges[0][0], mon.grid.edges[0][-1]
    pts = rng.uniform(lo - 0.5, hi + 0.5, (n, 2))
    edges = np.concatenate(mon.grid.edges)
    pts[: n // 4] = rng.choice(edges, (n // 4, 2))  # exactly on edges
    pts[n // 4 : n // 4 + 5] = [[np.nan, 0], [0, np.inf], [-np.inf, 0], [5, 0], [0, -5]]
    return pts


def test_check_and_check_many_agree(leaky: Built) -> None:
    mon = leaky.open()
    pts = _points(mon, 4000, 1)
    many = mon.check_many(pts)
    for k, x in enumerate(pts):
        r = mon.check(x)
        assert (r.steps, r.code, r.level, r.alert) == (
            many.steps[k],
            many.code[k],
            many.level[k],
            many.alert[k],
        )


def test_a_state_reads_the_level_of_a_cell_that_holds_it(leaky: Built) -> None:
    mon = leaky.open()
    pts = _points(mon, 2000, 2)
    many = mon.check_many(pts)
    inside = many.code <= DANGEROUS
    for x, lv in zip(pts[inside], many.level[inside], strict=True):
        cells = [
            np.flatnonzero((e[:-1] <= v) & (e[1:] >= v))
            for e, v in zip(mon.grid.edges, x, strict=True)
        ]
        assert any(mon.levels[i, j] == lv for i in cells[0] for j in cells[1])


def test_outside_and_non_finite_states_are_alerts(leaky: Built) -> None:
    mon = leaky.open()
    assert mon.check([5.0, 0.0]).code == OUTSIDE_GRID
    assert mon.check([float("nan"), 0.0]).code == NOT_FINITE
    assert mon.check([0.0, float("inf")]).code == NOT_FINITE
    for x in ([5.0, 0.0], [float("nan"), 0.0], [1.9, 1.9]):
        r = mon.check(x)
        assert r.alert and r.steps == 0
    assert mon.check([1.9, 1.9]).code == DANGEROUS  # outside {B ≥ 0}


def test_readings_follow_the_levels_and_the_horizon(drift: Built) -> None:
    mon = drift.open()
    lv = mon.levels.ravel()
    cells = [int(np.flatnonzero(lv == k)[0]) for k in (0, 1, 5, mon.steps + 1)]
    lo, hi = mon.grid.boxes(np.array(cells))
    centre = 0.5 * (lo + hi)
    got = [mon.check(c) for c in centre]
    assert [r.steps for r in got] == [0, 0, 4, mon.steps]
    assert [r.code for r in got] == [DANGEROUS, MAY_REACH, MAY_REACH, SAFE]
    short = Monitor.from_bytes(drift.monitor, [drift.key.public_key()], horizon=4)
    assert [short.check(c).alert for c in centre] == [True, True, False, False]
    assert short.check_many(centre).alert.tolist() == [True, True, False, False]


def test_mappings_and_bad_shapes(drift: Built) -> None:
    mon = drift.open()
    assert mon.check({"x": 0.0, "y": 0.0}) == mon.check([0.0, 0.0])
    with pytest.raises(InputError, match="coordinate"):
        mon.check({"x": 0.0})
    with pytest.raises(InputError, match="2 coordinates"):
        mon.check([0.0, 0.0, 0.0])
    with pytest.raises(InputError, match="not a number"):
        mon.check(["a", 0.0])  # type: ignore[list-item]
    with pytest.raises(InputError, match="shape"):
        mon.check_many(np.zeros((3, 3)))
    with pytest.raises(InputError, match="horizon"):
        Monitor.from_bytes(drift.monitor, [drift.key.public_key()], horizon=mon.steps + 1)
