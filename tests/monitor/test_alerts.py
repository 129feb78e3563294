"""Alert runs, lead times and contradictions over synthetic readings."""

from __future__ import annotations

import numpy as np

from abfcert.monitor.alerts import alerts, contradictions
from abfcert.monitor.runtime import DANGEROUS, MAY_REACH, OUTSIDE_GRID, SAFE, Readings


def _readings(steps: list[int], codes: list[int]) -> Readings:
    s = np.array(steps, dtype=np.int16)
    c = np.array(codes, dtype=np.uint8)
    return Readings(s, c != SAFE, c, np.zeros_like(c))


def test_runs_and_lead_times() -> None:
    S, M, D, O = SAFE, MAY_REACH, DANGEROUS, OUTSIDE_GRID
    r = _readings([4, 3, 2, 1, 0, 0, 0, 1, 4, 0], [S, S, M, M, M, D, D, S, M, O])
    times = np.arange(10) * 0.1
    rep = alerts(r, times)
    assert [(a.start_row, a.end_row, a.danger_row) for a in rep.alerts] == [(2, 6, 5), (8, 9, 9)]
    first = rep.alerts[0]
    assert first.lead_steps == 3 and abs(first.lead_seconds - 0.3) < 1e-12  # type: ignore[operator]
    assert first.steps_at_start == 2 and rep.reached_danger == 2
    assert rep.contradictions == [8]  # row 8 promised 4 steps, row 9 is outside the grid
    assert rep.alerts[0].as_dict()["reached_danger"] is True


def test_an_alert_that_clears() -> None:
    r = _readings([5, 2, 5], [SAFE, MAY_REACH, SAFE])
    rep = alerts(r, np.arange(3.0))
    assert len(rep.alerts) == 1 and rep.alerts[0].danger_row is None
    assert rep.alerts[0].lead_steps is None and rep.reached_danger == 0


def test_contradictions_need_danger_within_the_promise() -> None:
    r = _readings([3, 3, 3, 0], [SAFE, SAFE, SAFE, DANGEROUS])
    assert contradictions(r).tolist() == [0, 1, 2]
    r = _readings([2, 1, 0, 0], [MAY_REACH, MAY_REACH, MAY_REACH, DANGEROUS])
    assert contradictions(r).tolist() == []
    r = _readings([1, 1], [MAY_REACH, MAY_REACH])
    assert contradictions(r).tolist() == []
