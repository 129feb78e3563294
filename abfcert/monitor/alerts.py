"""Alerts over a trace, with their lead times.

An *alert* is a maximal run of consecutive rows whose reading is an alert (fewer guaranteed
safe steps than the horizon, a dangerous cell, or outside the grid). Its *lead time* is the
time from its first row to the first row of the run that is in danger (a dangerous cell or
outside the grid), if the trace gets there; otherwise the alert did not end in danger within
the trace. A trace that reaches danger sooner than a reading guaranteed (``danger_row − row ≤
steps`` for some earlier row) contradicts the monitor's claim: the recorded system is not the
modelled one, or an assumption (disturbance box, hidden box, period) was broken. Such rows are
reported, never hidden.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abfcert.monitor.runtime import DANGEROUS, OUTSIDE_GRID, REASONS, Readings


@dataclass(frozen=True)
class Alert:
    start_row: int
    end_row: int
    start_time: float
    end_time: float
    steps_at_start: int
    reason: str
    danger_row: int | None
    danger_time: float | None

    @property
    def lead_steps(self) -> int | None:
        return None if self.danger_row is None else self.danger_row - self.start_row

    @property
    def lead_seconds(self) -> float | None:
        return None if self.danger_time is None else self.danger_time - self.start_time

    def as_dict(self) -> dict[str, object]:
        return {
            "start_row": self.start_row,
            "end_row": self.end_row,
            "start_time": self.start_time,
            "end_time": self.end_time,
            "steps_at_start": self.steps_at_start,
            "reason": self.reason,
            "reached_danger": self.danger_row is not None,
            "danger_row": self.danger_row,
            "danger_time": self.danger_time,
            "lead_steps": self.lead_steps,
            "lead_seconds": self.lead_seconds,
        }


@dataclass(frozen=True)
class TraceReport:
    rows: int
    alerts: list[Alert]
    contradictions: list[int]  # rows whose guarantee the trace broke

    @property
    def reached_danger(self) -> int:
        return sum(a.danger_row is not None for a in self.alerts)


def in_danger(r: Readings) -> np.ndarray:
    """Rows in a dangerous cell or outside the grid."""
    return np.asarray((r.code == DANGEROUS) | (r.code == OUTSIDE_GRID), dtype=bool)


def contradictions(r: Readings) -> np.ndarray:
    """Rows i whose reading guaranteed s safe steps while the trace is in danger at a row
    ``j`` with ``i < j ≤ i + s`` (rows one period apart)."""
    danger = np.flatnonzero(in_danger(r))
    if danger.size == 0:
        return np.empty(0, dtype=np.int64)
    rows = np.arange(r.steps.size)
    k = np.searchsorted(danger, rows, side="right")  # the first danger row after each row
    j = danger[np.minimum(k, danger.size - 1)]
    bad = (k < danger.size) & (j - rows <= r.steps.astype(np.int64))
    return np.asarray(np.flatnonzero(bad), dtype=np.int64)


def alerts(r: Readings, times: np.ndarray) -> TraceReport:
    """The alert runs of a trace (see the module doc); ``times`` per row (s)."""
    a = np.asarray(r.alert, dtype=bool)
    danger = in_danger(r)
    out: list[Alert] = []
    n = a.size
    edges = np.flatnonzero(np.diff(np.concatenate([[0], a.astype(np.int8), [0]])))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        hit = np.flatnonzero(danger[start:stop])
        d = int(start + hit[0]) if hit.size else None
        out.append(
            Alert(
                start_row=int(start),
                end_row=int(stop - 1),
                start_time=float(times[start]),
                end_time=float(times[stop - 1]),
                steps_at_start=int(r.steps[start]),
                reason=REASONS[int(r.code[start])],
                danger_row=d,
                danger_time=None if d is None else float(times[d]),
            )
        )
    return TraceReport(n, out, [int(i) for i in contradictions(r)])
