"""The per-cell algorithm on one chunk of base cells (interval mode), top-down.

1. Classify (:mod:`~abfcert.check.classify`): ``B_U < 0`` outside, ``B_L > 0`` inside, else a
   boundary candidate, with a *proven zero* (:mod:`~abfcert.check.zeros`) when two probe points
   have provably opposite signs of B.
2. Bound L_f B over each candidate (:mod:`~abfcert.check.bounds`); ``> τ`` certifies.
3. Refine the others adaptively within a leaf budget (:mod:`~abfcert.check.refine`).
4. Search several of the leaves still pending for a proven violation
   (:mod:`~abfcert.check.witness`); a cell with one is a ``VIOLATION``, else ``UNDECIDED``.
5. Enclosure (:mod:`~abfcert.check.enclosure`) on the chunk's cells touching ∂D.

Steps 1, 2 and 5 run chunk by chunk (:func:`check_chunk`); steps 3 and 4 then run on the
cells left open (:func:`refine_cells`), with a per-cell leaf budget that may be shared out of a
global one (:mod:`~abfcert.check.pool`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from abfcert.check import enclosure
from abfcert.check.bounds import LeafBounds, leaf_bounds
from abfcert.check.classify import classify
from abfcert.check.condition import certifies, lie_enough
from abfcert.check.geometry import level_set_area, orientation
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
from abfcert.check.witness import Witnesses, float_sign_change, search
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
    enclosure_proven: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    depth: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int16))
    exhausted: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=bool))
    budget: int = 0  # the leaf budget each open cell was refined with (0: none was open)
    opened: int = 0  # boundary cells their own bound did not certify (refined and searched)
    enclosure_leaves: int = 0  # boxes bounded by the enclosure proof
    witness_levels: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int16))


@dataclass(frozen=True)
class Violations:
    """Per boundary cell its decision; the proved witnesses and the rows they belong to."""

    status: np.ndarray
    witnesses: Witnesses | None
    rows: np.ndarray
    searched: int


RANKED_LEAVES = 16
"""Per uncertified cell, the leaves with the smallest Lie lower bounds that are ranked for the
search (those where float evaluation of B changes sign come first)."""


def searched_leaves(p: Problem, pend: Leaves, per_cell: int) -> np.ndarray:
    """Up to ``per_cell`` pending leaves per cell to search: among its RANKED_LEAVES leaves of
    smallest Lie lower bound, first those where B visibly changes sign, each group by Lie
    lower bound. The order depends on the cell's own leaves only."""
    order = np.lexsort((pend.lie, pend.owner))
    owner = pend.owner[order]
    start = np.r_[0, np.nonzero(owner[1:] != owner[:-1])[0] + 1]
    rank = np.arange(order.size) - np.repeat(start, np.diff(np.r_[start, order.size]))
    top = order[rank < RANKED_LEAVES]
    crosses = float_sign_change(p, pend.lo[top], pend.hi[top])
    lie = np.where(np.isnan(pend.lie[top]), np.inf, pend.lie[top])
    top = top[np.lexsort((lie, ~crosses, pend.owner[top]))]
    owner = pend.owner[top]
    start = np.r_[0, np.nonzero(owner[1:] != owner[:-1])[0] + 1]
    rank = np.arange(top.size) - np.repeat(start, np.diff(np.r_[start, top.size]))
    return top[rank < per_cell]  # type: ignore[no-any-return]


def prove_violations(p: Problem, s: Settings, pend: Leaves, n: int) -> Violations:
    """Decide the ``n`` boundary cells: certified unless a leaf is pending; a pending cell is a
    violation when the search proves one in one of its searched leaves (continuous loop only:
    witnesses refute the continuous-time condition). One witness per cell is kept: the one
    of its searched leaves that comes first in the search order."""
    status = np.full(n, CERTIFIED, dtype=np.uint8)
    status[pend.owner] = UNDECIDED
    none = Violations(status, None, np.empty(0, dtype=np.int64), 0)
    if not (pend.size and p.candidate.loop.kind == "continuous" and s.search):
        return none
    if s.near_boundary_only:
        return none
    chosen = searched_leaves(p, pend, s.witness_leaves)
    w = search(p, pend.lo[chosen], pend.hi[chosen], depth=s.witness_depth, tight=s.tight)
    owner = pend.owner[chosen]
    hit = np.nonzero(w.proved)[0]
    first = hit[np.r_[True, owner[hit][1:] != owner[hit][:-1]]] if hit.size else hit
    rows = owner[first]
    status[rows] = VIOLATION
    return Violations(status, w.take(first), rows, int(np.unique(owner).size))


@dataclass(frozen=True)
class Refined:
    """Step 3 and 4 on some boundary cells (see :func:`refine_cells`)."""

    status: np.ndarray
    leaves: np.ndarray
    depth: np.ndarray
    exhausted: np.ndarray
    lie_lo: F64
    area_total: F64
    area_leak: F64
    leak_lo: F64
    leak_hi: F64
    witness_cells: np.ndarray
    witness_levels: np.ndarray
    witnesses: Witnesses | None
    searched: int


class _Searcher:
    """The ``decide`` hook of the refinement: searches each cell's pending leaves once per
    depth it reaches (unless it is already a violation) and keeps the first witness found,
    with the depth at which it was found."""

    def __init__(self, p: Problem, s: Settings, n: int) -> None:
        self.p, self.s, self.n = p, s, n
        self.violation = np.zeros(n, dtype=bool)
        self.searched_at = np.full(n, -1, dtype=np.int16)
        self.found: list[tuple[np.ndarray, Witnesses, np.ndarray]] = []

    def __call__(self, pend: Leaves, depth: np.ndarray) -> np.ndarray:
        fresh = ~self.violation & (self.searched_at != depth)
        todo = pend.take(np.nonzero(fresh[pend.owner])[0])
        v = prove_violations(self.p, self.s, todo, self.n)
        self.searched_at[todo.owner] = depth[todo.owner]
        if v.witnesses is not None and v.rows.size:
            self.violation[v.rows] = True
            self.found.append((v.rows, v.witnesses, depth[v.rows].copy()))
        return self.violation.copy()

    def result(self, pend: Leaves) -> tuple[Violations, np.ndarray]:
        """The decisions, and the depth at which each witness was found."""
        status = np.full(self.n, CERTIFIED, dtype=np.uint8)
        status[pend.owner] = UNDECIDED
        status[self.violation] = VIOLATION
        searched = int((self.searched_at >= 0).sum())
        if not self.found:
            return Violations(status, None, np.empty(0, dtype=np.int64), searched), np.empty(
                0, dtype=np.int16
            )
        rows = np.concatenate([r for r, _, _ in self.found])
        w = Witnesses.concat([w for _, w, _ in self.found])
        levels = np.concatenate([lv for _, _, lv in self.found])
        order = np.argsort(rows, kind="stable")  # in cell order, whatever the depth
        return Violations(status, w.take(order), rows[order], searched), levels[order]


class _Replay:
    """The ``decide`` hook of a re-check: stops the recorded violation cells at the depth at
    which their witnesses were found (so the refinement, hence every bound, is the original
    one); the witnesses themselves are re-proved separately."""

    def __init__(self, rows: np.ndarray, levels: np.ndarray, n: int) -> None:
        self.rows, self.levels = rows, levels
        self.stopped = np.zeros(n, dtype=bool)

    def __call__(self, pend: Leaves, depth: np.ndarray) -> np.ndarray:
        present = np.zeros(self.stopped.size, dtype=bool)
        present[pend.owner] = True
        hit = present[self.rows] & (depth[self.rows] == self.levels)
        self.stopped[self.rows[hit]] = True
        return self.stopped.copy()


def _cell_bounds(p: Problem, s: Settings, lo: F64, hi: F64) -> LeafBounds:
    """The base cells' bounds as the settings ask for them (see :func:`leaf_bounds`)."""
    return leaf_bounds(
        p,
        lo,
        hi,
        tight=s.tight,
        lie=s.lie_bound,
        enough=lie_enough(p, s),
        monotone=s.monotone_controls,
    )


def refine_cells(
    p: Problem, grid: Grid, s: Settings, cells: np.ndarray, max_leaves: int
) -> Refined:
    """Steps 3 and 4 on the boundary cells ``cells`` (flat indices) not certified by their
    own bound: refinement within ``max_leaves`` leaves each, interleaved with the search (a
    cell proved a violation stops refining)."""
    lo, hi = grid.boxes(cells)
    lb = _cell_bounds(p, s, lo, hi)
    searcher = _Searcher(p, s, cells.size)
    decide: _Searcher | _Replay | None = None
    if p.candidate.loop.kind == "continuous" and not s.near_boundary_only:
        decide = searcher if s.search else _replay(s, cells)
    ref = refine(p, s, lo, hi, lb, max_leaves=max_leaves, decide=decide)
    leak_lo, leak_hi = leak_hulls(ref.pending, cells.size)
    v, levels = searcher.result(ref.pending)
    return Refined(
        status=v.status,
        leaves=ref.leaves,
        depth=ref.depth,
        exhausted=ref.exhausted,
        # a cell whose leaves all dropped out has no Lie bound to report
        lie_lo=np.where(ref.lie_worst == np.inf, np.nan, ref.lie_worst),
        area_total=ref.area_total,
        area_leak=ref.area_leak,
        leak_lo=leak_lo,
        leak_hi=leak_hi,
        witness_cells=cells[v.rows],
        witness_levels=levels,
        witnesses=v.witnesses,
        searched=v.searched,
    )


def _replay(s: Settings, cells: np.ndarray) -> _Replay:
    """The replay hook for the recorded stops (``s.stop_at``: (cell, depth) pairs) among
    ``cells``."""
    stops = dict(s.stop_at)
    rows = np.array([i for i, c in enumerate(cells) if int(c) in stops], dtype=np.int64)
    levels = np.array([stops[int(cells[i])] for i in rows], dtype=np.int16)
    return _Replay(rows, levels, cells.size)


def check_chunk(p: Problem, grid: Grid, s: Settings, index: np.ndarray) -> ChunkResult:
    """Steps 1, 2 and 5 on the base cells ``index``. A boundary candidate that its own Lie
    bound does not certify is left ``UNDECIDED`` here, its refinement and search to
    :func:`refine_cells` (run by :mod:`~abfcert.check.pool` once every chunk is classified, so
    that the leaf budget can be shared over the whole grid)."""
    status, b_lo, b_hi = classify(p, grid, s, index)
    rows = np.nonzero(status == BOUNDARY)[0]
    lo, hi = grid.boxes(index[rows])
    n = rows.size
    zero, pair = proven_zeros(p, lo, hi)
    lb = _cell_bounds(p, s, lo, hi)
    orient = orientation(lb.g_lo, lb.g_hi, grid.widths()) if n else np.zeros(0, dtype=np.int8)
    ok = certifies(p, lb, s.tau)
    status[rows] = np.where(ok, CERTIFIED, UNDECIDED)
    area = level_set_area(lb.g_lo, lb.g_hi, lo, hi, p.domain_hi - p.domain_lo)
    d = lo.shape[1]
    enc_failed, enc_worst, enc_proven, enc_leaves = enclosure.enclosure_failures(
        p, grid, s, index, status
    )
    return ChunkResult(
        index=index,
        status=status,
        b_index=index[rows],
        zero=zero,
        zero_pair=pair,
        b_lo=b_lo[rows],
        b_hi=b_hi[rows],
        lie_lo=lb.lie_lo,
        orient=orient,
        area_total=area,
        area_leak=np.where(ok, 0.0, area),
        leaves=np.ones(n, dtype=np.int64),
        leak_lo=np.where(ok[:, None], np.nan, lo) if n else np.empty((0, d)),
        leak_hi=np.where(ok[:, None], np.nan, hi) if n else np.empty((0, d)),
        enclosure_failed=enc_failed,
        enclosure_worst=enc_worst,
        enclosure_proven=enc_proven,
        enclosure_leaves=enc_leaves,
        depth=np.zeros(n, dtype=np.int16),
        exhausted=np.zeros(n, dtype=bool),
    )


def apply_refined(cells: ChunkResult, rows: np.ndarray, r: Refined) -> None:
    """Write the refined results of the boundary rows ``rows`` into ``cells`` (in place)."""
    cells.status[np.searchsorted(cells.index, cells.b_index[rows])] = r.status
    for name in ("leaves", "depth", "exhausted", "lie_lo", "area_total", "area_leak"):
        getattr(cells, name)[rows] = getattr(r, name)
    cells.leak_lo[rows] = r.leak_lo
    cells.leak_hi[rows] = r.leak_hi


__all__ = [
    "CERTIFIED",
    "INSIDE",
    "OUTSIDE",
    "STATUS_NAMES",
    "UNDECIDED",
    "VIOLATION",
    "ChunkResult",
    "Refined",
    "apply_refined",
    "check_chunk",
    "probe_point",
    "refine_cells",
]
