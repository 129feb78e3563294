"""Per box: the held controls, the one-period enclosure and what it meets on the grid.

For boxes X over the domain dimensions (base cells or their sub-boxes):

* the held control is bounded by ``sat_U(π)`` over X × H × W × S (the controller's sound
  bounds, CROWN for ReLU networks, saturated exactly as the environment clips —
  :func:`abfcert.check.bounds.control_bounds`); a sub-box may reuse its cell's bound (it
  contains the sub-box's), optionally intersected with its own;
* the enclosure (:func:`abfcert.monitor.enclosure.one_step`) gives the tube and the endpoint;
* ``first``: no enclosure, or the tube or the endpoint leaves the domain, or the tube meets a
  dangerous cell (a summed-area count over the cells it meets);
* the endpoint's index box on the grid: the cells whose interior it meets (a strict
  footprint, :mod:`abfcert.monitor.footprint`) — the state at the next sampling instant lies
  in one of them.

Every bound computation that uses matrix products runs on fixed row batches
(:func:`abfcert.interval.batching.map_fixed_batches`), so a box's result depends on that box
only, never on chunking or worker count.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abfcert.check.bounds import control_bounds, variable_boxes
from abfcert.check.grid import Grid
from abfcert.check.problem import Problem
from abfcert.interval.batching import map_fixed_batches
from abfcert.interval.rounding import F64
from abfcert.monitor.counting import box_counts
from abfcert.monitor.enclosure import one_step
from abfcert.monitor.footprint import footprint


@dataclass(frozen=True)
class BoxReach:
    """Per box: ``first`` (danger within the first period), the endpoint's cell-index box, and
    ``failed`` (no enclosure was proved: ``first`` is set)."""

    first: np.ndarray
    k_lo: np.ndarray
    k_hi: np.ndarray
    failed: np.ndarray


def held_controls(p: Problem, lo: F64, hi: F64) -> tuple[F64, F64]:
    """Saturated controller bounds over each box × H × W × S (fixed row batches)."""
    if lo.shape[0] == 0:
        return np.empty((0, p.control_lo.size)), np.empty((0, p.control_lo.size))

    def rows(a: F64, b: F64) -> tuple[F64, F64]:
        v_lo, v_hi = variable_boxes(p, a, b)
        return control_bounds(p, v_lo, v_hi)

    u_lo, u_hi = map_fixed_batches(rows, [lo, hi])
    return u_lo, u_hi


def reach(
    p: Problem,
    grid: Grid,
    danger_table: np.ndarray,
    lo: F64,
    hi: F64,
    u_lo: F64,
    u_hi: F64,
    dt: float,
    substeps: int,
) -> BoxReach:
    """See the module doc; ``danger_table`` is the summed-area table of the dangerous cells."""
    v_lo, v_hi = variable_boxes(p, lo, hi)
    step = one_step(p, v_lo, v_hi, lo, hi, u_lo, u_hi, dt, substeps)
    tube = footprint(grid, step.tube_lo, step.tube_hi)
    end = footprint(grid, step.end_lo, step.end_hi, strict=True)
    first = ~step.ok | tube.leaves | end.leaves
    ok = np.flatnonzero(~first)
    first[ok] = box_counts(danger_table, tube.k_lo[ok], tube.k_hi[ok]) > 0
    return BoxReach(first, end.k_lo, end.k_hi, ~step.ok)
