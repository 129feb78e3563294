"""The per-cell algorithm on one chunk of base cells (interval mode), top-down.

1. Classify (:mod:`~abfcert.check.classify`): ``B_U < 0`` outside, ``B_L > 0`` inside, else a
   boundary candidate, with a *proven zero* (:mod:`~abfcert.check.zeros`) when two probe points
   have provably opposite signs of B.
2. Bound L_f B over each candidate (:mod:`~abfcert.check.bounds`); ``> τ`` certifies.
3. Refine the others (:mod:`~abfcert.check.refine`).
4. Search the leaves still pending for a proven violation (:mod:`~abfcert.check.witness`);
   a cell with one is a ``VIOLATION``, otherwise ``UNDECIDED``.
5. Enclosure (:mod:`~abfcert.check.enclosure`) on the chunk's cells touching ∂D.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from abfcert.check import enclosure
from abfcert.check.bounds import leaf_bounds
from abfcert.check.classify import classify
from abfcert.check.geometry import orientation
from abfcert.check.grid import Grid
from abfcert.check.problem import Problem
from abfcert.check.refine import Leaves, leak_hulls, refine
from abfcert.check.settings import Settings
from abfcert.check.status import (
    BOUNDARY,
    CERTIFIED,
    INSIDE,
    OUTSIDE,
    STATUS_NAMES,
    UNDECIDED,
    VIOLATION,
)
from abfcert.check.witness import Witnesses, search
from abfcert.check.zeros import probe_point, proven_zeros
from abfcert.interval.rounding import F64


@dataclass
class ChunkResult:
    """Results for the base cells ``index``; boundary arrays are aligned with ``b_index``."""

    index: np.ndarray
    status: np.ndarray  # uint8 per cell
    b_index: np.ndarray  # flat indices of boundary candidates (status >= CERTIFIED)
    zero: np.ndarray  # proven zero
    zero_pair: np.ndarray  # probe pair (neg, pos) encoded neg * 64 + pos, or -1
    b_lo: F64
    b_hi: F64
    lie_lo: F64  # worst (smallest) Lie lower bound over the cell's final leaves
    orient: np.ndarray  # int8 orientation class
    area_total: F64
    area_leak: F64
    leaves: np.ndarray  # leaves examined per cell
    leak_lo: F64  # hull of the uncertified leaves (NaN when certified)
    leak_hi: F64
    enclosure_failed: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    enclosure_worst: F64 = field(default_factory=lambda: np.empty(0))
    witness_cells: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    witnesses: Witnesses | None = None
    searched: int = 0


@dataclass(frozen=True)
class Violations:
    """Per boundary cell its decision; the proved witnesses and the rows they belong to."""

    status: np.ndarray
    witnesses: Witnesses | None
    rows: np.ndarray
    searched: int


def _searched_leaves(pend: Leaves) -> np.ndarray:
    """One leaf per uncertified cell: the one with the smallest Lie lower bound."""
    order = np.lexsort((pend.lie, pend.owner))
    return order[np.r_[True, pend.owner[order][1:] != pend.owner[order][:-1]]]


def prove_violations(p: Problem, s: Settings, pend: Leaves, n: int) -> Violations:
    """Decide the ``n`` boundary cells: certified unless a leaf is pending; a pending cell is a
    violation when the search proves one in its searched leaf (continuous loop only: witnesses
    refute the continuous-time condition)."""
    status = np.full(n, CERTIFIED, dtype=np.uint8)
    status[pend.owner] = UNDECIDED
    none = Violations(status, None, np.empty(0, dtype=np.int64), 0)
    if not (pend.size and p.candidate.loop.kind == "continuous" and s.search):
        return none
    if s.near_boundary_only:
        return none
    first = _searched_leaves(pend)
    w = search(p, pend.lo[first], pend.hi[first], depth=s.witness_depth, tight=s.tight)
    hit = w.proved
    rows = pend.owner[first][hit]
    status[rows] = VIOLATION
    return Violations(status, w.take(hit), rows, int(first.size))


def check_chunk(p: Problem, grid: Grid, s: Settings, index: np.ndarray) -> ChunkResult:
    """Steps 1–5 on the base cells ``index``."""
    status, b_lo, b_hi = classify(p, grid, s, index)
    rows = np.nonzero(status == BOUNDARY)[0]
    lo, hi = grid.boxes(index[rows])
    n = rows.size
    zero, pair = proven_zeros(p, lo, hi)
    lb = leaf_bounds(p, lo, hi, tight=s.tight)
    orient = orientation(lb.g_lo, lb.g_hi, grid.widths()) if n else np.zeros(0, dtype=np.int8)
    ref = refine(p, s, lo, hi, lb)
    leak_lo, leak_hi = leak_hulls(ref.pending, n)
    v = prove_violations(p, s, ref.pending, n)
    status[rows] = v.status
    enc_failed, enc_worst = enclosure.enclosure_failures(p, grid, s, index, status)
    return ChunkResult(
        index=index,
        status=status,
        b_index=index[rows],
        zero=zero,
        zero_pair=pair,
        b_lo=b_lo[rows],
        b_hi=b_hi[rows],
        # a cell whose leaves all dropped out has no Lie bound to report
        lie_lo=np.where(ref.lie_worst == np.inf, np.nan, ref.lie_worst),
        orient=orient,
        area_total=ref.area_total,
        area_leak=ref.area_leak,
        leaves=ref.leaves,
        leak_lo=leak_lo,
        leak_hi=leak_hi,
        enclosure_failed=enc_failed,
        enclosure_worst=enc_worst,
        witness_cells=index[rows[v.rows]],
        witnesses=v.witnesses,
        searched=v.searched,
    )


__all__ = [
    "CERTIFIED",
    "INSIDE",
    "OUTSIDE",
    "STATUS_NAMES",
    "UNDECIDED",
    "VIOLATION",
    "ChunkResult",
    "check_chunk",
    "probe_point",
]
