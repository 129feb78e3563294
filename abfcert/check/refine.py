"""Step 3 of the cell pipeline: refinement of the boundary cells the Lie bound did not certify.

A pending leaf is split into its 2^d children (``split = "all"``), or into two halves along
one dimension, the dimensions taken in turn level after level (``"cyclic"``: after d levels
every leaf has been halved once along each dimension, as one ``"all"`` level would, but
children that {B = 0} misses drop out, and children that certify stop, after each halving
rather than after all d, and a cell's budget is spent in steps of 2 rather than 2^d leaves:
measured on a 5-D barrier, more open cells certify at the same budget, in more time). Either way the
children tile the leaf exactly; children whose B bounds exclude 0 drop out (``{B = 0}`` does
not meet them); the others get their own Lie bound, and
those that certify are done. A cell is certified when none of its leaves is left pending.
Refinement is adaptive: it goes on, level after level, for every cell that is still
undecided, and stops for a cell only when its next split would exceed its leaf budget (its
leaves are kept whole, pending), when its bounds have overflowed for FUTILE_LEVELS levels, or
at the settings' maximum depth. Every step depends on the
cell alone, never on the other cells refined with it.

With ``split_disturbances`` (continuous loop) a leaf is a box of state × W, and W's axes are
split with the domain's (``all``: 2^(d+q) children; ``cyclic``: W's axes come after the
domain's in the turn). A leaf's condition is then proved over its piece of W; the pieces tile
W, so a cell is certified for every disturbance exactly when none of its leaves is pending.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from abfcert.check.bounds import LeafBounds, disturbance_boxes, leaf_bounds, value_bounds
from abfcert.check.condition import certifies, lie_enough
from abfcert.check.geometry import level_set_area
from abfcert.check.grid import split, split_along
from abfcert.check.problem import Problem
from abfcert.check.settings import Settings
from abfcert.interval.rounding import F64


@dataclass(frozen=True)
class Leaves:
    """Pending leaves: the cell (row) each belongs to, its box, its sub-box of the disturbances
    W (the whole of W unless the refinement splits W), Lie lower bound and gradient, and
    (sample-and-hold) its hold-period enclosure, (n, 0) otherwise."""

    owner: np.ndarray
    lo: F64
    hi: F64
    w_lo: F64
    w_hi: F64
    lie: F64
    g_lo: F64
    g_hi: F64
    e_lo: F64
    e_hi: F64
    e32: F64

    @property
    def size(self) -> int:
        return int(self.owner.size)

    def take(self, rows: np.ndarray) -> Leaves:
        return Leaves(
            self.owner[rows],
            self.lo[rows],
            self.hi[rows],
            self.w_lo[rows],
            self.w_hi[rows],
            self.lie[rows],
            self.g_lo[rows],
            self.g_hi[rows],
            self.e_lo[rows],
            self.e_hi[rows],
            self.e32[rows],
        )

    @staticmethod
    def of(owner: np.ndarray, lo: F64, hi: F64, w: tuple[F64, F64], lb: LeafBounds) -> Leaves:
        none = np.empty((owner.size, 0))
        e_lo = none if lb.e_lo is None else lb.e_lo
        e_hi = none if lb.e_hi is None else lb.e_hi
        e32 = none if lb.e32 is None else lb.e32
        return Leaves(owner, lo, hi, w[0], w[1], lb.lie_lo, lb.g_lo, lb.g_hi, e_lo, e_hi, e32)

    @property
    def held(self) -> tuple[F64, F64, F64] | None:
        """The hold-period enclosures and float32 error bounds (sample-and-hold), else None."""
        return (self.e_lo, self.e_hi, self.e32) if self.e_lo.shape[1] else None

    @staticmethod
    def concat(a: Leaves, b: Leaves) -> Leaves:
        return Leaves(
            *(np.concatenate([getattr(a, f), getattr(b, f)]) for f in Leaves.__dataclass_fields__)
        )


@dataclass(frozen=True)
class Refinement:
    """Per boundary cell: leaves examined, the deepest level of its final leaves, whether its
    leaf budget stopped it, the worst Lie lower bound over its final leaves (inf when they all
    dropped out), the level-set area of all its final leaves and of its pending ones; and the
    leaves left pending (uncertified)."""

    leaves: np.ndarray
    depth: np.ndarray
    exhausted: np.ndarray
    lie_worst: F64
    area_total: F64
    area_leak: F64
    pending: Leaves


FUTILE_LEVELS = 2
"""A cell stops refining once this many successive levels looked futile (:func:`_stalled`)."""

EXTRAPOLATE_FROM = 3
"""The level from which a cell's convergence is extrapolated."""


def _stalled(
    futile: np.ndarray, worst: F64, prev: F64, level: int, tau: float, extrapolate: bool
) -> np.ndarray:
    """Count, per cell with pending leaves, successive futile levels: every pending leaf's Lie
    bound overflowed (halving does not bring it back), or — from EXTRAPOLATE_FROM on, for the
    boundary condition — the worst bound is below τ and would stay below it after gaining as
    much again as at the last level (interval bounds converge linearly in the leaf width, which
    halves each level, so what they can still gain is about their last gain; two such levels
    in a row are asked for). Stopping only ends the
    attempt to prove a cell; it never decides one."""
    pending = np.isfinite(worst) | (worst == -np.inf)
    bad = pending & (worst == -np.inf)
    if extrapolate and level >= EXTRAPOLATE_FROM:
        with np.errstate(invalid="ignore"):
            gain = worst - prev
            slow = np.isfinite(worst) & np.isfinite(prev) & (worst + gain < tau)
        bad |= pending & slow & (worst < tau)
    return np.where(bad, futile + 1, 0).astype(np.int8)


SEARCH_EVERY = 2
"""Levels between two calls of the ``decide`` hook (a violation search) during refinement; the
first call is after that many levels (most open cells certify within them), the last one at
the end."""

Decide = Callable[[Leaves, np.ndarray], np.ndarray]
"""``decide(pending, depth) -> mask``: given pending leaves and every cell's current depth, per
cell whether it is decided otherwise (a proven violation), so that its refinement stops."""


@dataclass
class _Cells:
    """Per-cell bookkeeping of one refinement (rows = the boundary cells refined)."""

    leaves: np.ndarray
    depth: np.ndarray
    exhausted: np.ndarray
    lie_worst: F64
    area_total: F64
    futile: np.ndarray
    prev_worst: F64

    @staticmethod
    def start(lb: LeafBounds, ok0: np.ndarray) -> _Cells:
        n = ok0.size
        return _Cells(
            leaves=np.ones(n, dtype=np.int64),
            depth=np.zeros(n, dtype=np.int16),
            exhausted=np.zeros(n, dtype=bool),
            lie_worst=lb.lie_lo.copy(),
            area_total=np.zeros(n),
            futile=np.zeros(n, dtype=np.int8),
            prev_worst=np.where(ok0, np.inf, lb.lie_lo),
        )


def _rows_of(lb: LeafBounds, rows: np.ndarray) -> LeafBounds:
    """The bounds of the leaves ``rows``."""
    e_lo = None if lb.e_lo is None else lb.e_lo[rows]
    e_hi = None if lb.e_hi is None else lb.e_hi[rows]
    e32 = None if lb.e32 is None else lb.e32[rows]
    return LeafBounds(
        lb.b_lo[rows],
        lb.b_hi[rows],
        lb.g_lo[rows],
        lb.g_hi[rows],
        lb.lie_lo[rows],
        lb.lie_hi[rows],
        e_lo,
        e_hi,
        e32,
    )


def _move(active: Leaves, frozen: Leaves, stop: np.ndarray) -> tuple[Leaves, Leaves]:
    """The leaves of cells ``stop`` (a per-cell mask) move from active to frozen (pending)."""
    hit = stop[active.owner]
    return active.take(np.nonzero(~hit)[0]), Leaves.concat(frozen, active.take(np.nonzero(hit)[0]))


def split_columns(p: Problem, s: Settings) -> np.ndarray:
    """The disturbance columns (indices into ``p.disturbance_columns``) the refinement
    splits: those of positive width, when ``s.split_disturbances`` and the loop is continuous;
    none otherwise.

    Why only the continuous loop: there a leaf's condition is ``L_f B(x, w) > τ`` for the
    state and the disturbance at one instant, so proving it over every piece of W proves it
    over W. In the sample-and-hold loop the held control read the disturbance at the last
    sample and the hold period's enclosure integrates f over the disturbance of the whole
    period; neither is the current disturbance, so neither may be narrowed to its piece."""
    if not s.split_disturbances or p.hold_dt is not None:
        return np.empty(0, dtype=np.int64)
    wc = list(p.disturbance_columns)
    return np.nonzero(p.var_hi[wc] > p.var_lo[wc])[0]


def disturbance_share(p: Problem, w_lo: F64, w_hi: F64, cols: np.ndarray) -> F64:
    """Per leaf, the share of W its disturbance sub-box covers (the product over the split
    columns of the width ratios; 1 when W is not split). A cell's level-set area weighs its
    leaves' areas by it: the leaves tile state × W, so over every state point the shares of
    the leaves containing it sum to 1, and the area is counted once."""
    if cols.size == 0:
        return np.ones(w_lo.shape[0])
    wc = np.asarray(p.disturbance_columns)[cols]
    width = p.var_hi[wc] - p.var_lo[wc]
    return np.asarray(np.prod((w_hi[:, cols] - w_lo[:, cols]) / width, axis=1))


def cyclic_axis(level: int, n_axes: int) -> int:
    """The axis a ``cyclic`` level halves: the axes in turn, from level 1."""
    return (level - 1) % n_axes


def split_leaves(
    s: Settings, lo: F64, hi: F64, w_lo: F64, w_hi: F64, cols: np.ndarray, level: int
) -> tuple[F64, F64, F64, F64, np.ndarray]:
    """The children of each leaf over the split axes: the domain dimensions, then the split
    disturbance columns (all at once, or one axis a level in turn for ``cyclic``), and per
    child whether it is genuine (see :func:`abfcert.check.grid.split`)."""
    d = lo.shape[1]
    box_lo = np.concatenate([lo, w_lo[:, cols]], axis=1)
    box_hi = np.concatenate([hi, w_hi[:, cols]], axis=1)
    if s.split == "cyclic":
        c_lo, c_hi, real = split_along(box_lo, box_hi, cyclic_axis(level, box_lo.shape[1]))
    else:
        c_lo, c_hi, real = split(box_lo, box_hi)
    k = c_lo.shape[0] // max(1, lo.shape[0])
    cw_lo, cw_hi = np.repeat(w_lo, k, axis=0), np.repeat(w_hi, k, axis=0)
    cw_lo[:, cols], cw_hi[:, cols] = c_lo[:, d:], c_hi[:, d:]
    return c_lo[:, :d], c_hi[:, :d], cw_lo, cw_hi, real


def _next_level(
    p: Problem, s: Settings, c: _Cells, active: Leaves, level: int, cols: np.ndarray
) -> Leaves:
    """Split every active leaf, drop the children B does not cross, bound the others, record
    the certified ones; returns the uncertified children."""
    n = c.leaves.size
    dom_w = p.domain_hi - p.domain_lo
    d = active.lo.shape[1]
    k = _children(s, d + cols.size)
    ch_lo, ch_hi, cw_lo, cw_hi, real = split_leaves(
        s, active.lo, active.hi, active.w_lo, active.w_hi, cols, level
    )
    parent = np.repeat(active.owner, k)
    # a child inherits its parent's hold-period enclosure (as it contains the child's)
    keep = np.repeat(np.arange(active.size), k)
    c.lie_worst[np.unique(active.owner)] = np.inf  # refined: worst over the new leaves
    ch_lo, ch_hi, parent, keep = ch_lo[real], ch_hi[real], parent[real], keep[real]
    cw_lo, cw_hi = cw_lo[real], cw_hi[real]
    if s.split == "cyclic" and cyclic_axis(level, d + cols.size) >= d:
        crossing = np.ones(ch_lo.shape[0], dtype=bool)  # halved along W: the parent's box
    else:
        vb_lo, vb_hi = value_bounds(p, ch_lo, ch_hi, tight=s.tight)
        crossing = ~((vb_hi < 0) | (vb_lo > 0))  # NaN bounds prove nothing: kept
    ch_lo, ch_hi, parent = ch_lo[crossing], ch_hi[crossing], parent[crossing]
    cw_lo, cw_hi, keep = cw_lo[crossing], cw_hi[crossing], keep[crossing]
    c.leaves += np.bincount(parent, minlength=n)
    c.depth[np.unique(parent)] = level
    held = active.held
    start = None if held is None else (held[0][keep], held[1][keep], held[2][keep])
    clb = leaf_bounds(
        p,
        ch_lo,
        ch_hi,
        tight=s.tight,
        start=start,
        lie=s.lie_bound,
        enough=lie_enough(p, s),
        monotone=s.monotone_controls,
        disturbances=(cw_lo, cw_hi),
    )
    good = certifies(p, clb, s.tau)
    area = level_set_area(clb.g_lo[good], clb.g_hi[good], ch_lo[good], ch_hi[good], dom_w)
    np.add.at(
        c.area_total, parent[good], area * disturbance_share(p, cw_lo[good], cw_hi[good], cols)
    )
    np.minimum.at(c.lie_worst, parent, clb.lie_lo)
    return Leaves.of(parent, ch_lo, ch_hi, (cw_lo, cw_hi), clb).take(np.nonzero(~good)[0])


def _children(s: Settings, d: int) -> int:
    return 2 if s.split == "cyclic" else 1 << d


def _round(s: Settings, d: int) -> int:
    """Levels that halve every dimension once: the unit of depth, stalling and searching."""
    return d if s.split == "cyclic" else 1


def refine(
    p: Problem,
    s: Settings,
    lo: F64,
    hi: F64,
    lb: LeafBounds,
    *,
    max_leaves: int | None = None,
    decide: Decide | None = None,
) -> Refinement:
    """Refine the boundary cells ``lo, hi`` (their bounds ``lb``) as the module doc says,
    adaptively: a cell is refined until it is decided, its leaf budget (``max_leaves``, else
    the settings') would be exceeded by its next split, its bounds stall (:func:`_stalled`),
    or ``s.depth`` levels. ``decide`` is called on the leaves of the cells still being refined
    every SEARCH_EVERY levels, and on all pending leaves at the end; a cell it decides stops
    there (its leaves stay pending). A cell's calls depend on its own refinement only."""
    budget = s.max_leaves_per_cell if max_leaves is None else max_leaves
    n = lo.shape[0]
    dom_w = p.domain_hi - p.domain_lo
    ok0 = certifies(p, lb, s.tau)
    c = _Cells.start(lb, ok0)
    c.area_total[ok0] = level_set_area(lb.g_lo[ok0], lb.g_hi[ok0], lo[ok0], hi[ok0], dom_w)
    rows = np.nonzero(~ok0)[0]
    active = Leaves.of(
        rows, lo[rows], hi[rows], disturbance_boxes(p, rows.size), _rows_of(lb, rows)
    )
    frozen = active.take(np.empty(0, dtype=np.int64))
    cols = split_columns(p, s)
    k = _children(s, lo.shape[1] + cols.size)
    per = _round(s, lo.shape[1] + cols.size)
    levels = 0 if s.near_boundary_only else s.depth * per
    for level in range(1, levels + 1):
        done_levels = level - 1
        searched = done_levels and done_levels % (SEARCH_EVERY * per) == 0
        if decide is not None and searched and active.size:
            active, frozen = _move(active, frozen, decide(active, c.depth))
        # over budget: the cell's leaves stay as they are (pending) instead of being split
        counts = np.bincount(active.owner, minlength=n)
        over = (counts * k + c.leaves > budget) & (counts > 0)
        c.exhausted |= over
        active, frozen = _move(active, frozen, over)
        if active.size == 0:
            break
        active = _next_level(p, s, c, active, level, cols)
        if level % per:
            continue  # a cyclic round is judged whole: one halving gains along one dimension
        worst = np.full(n, np.inf)
        np.minimum.at(worst, active.owner, np.where(np.isnan(active.lie), -np.inf, active.lie))
        c.futile = _stalled(c.futile, worst, c.prev_worst, level // per, s.tau, p.gamma is None)
        c.prev_worst = worst
        c.exhausted |= c.futile >= FUTILE_LEVELS
        active, frozen = _move(active, frozen, c.futile >= FUTILE_LEVELS)
    pend = Leaves.concat(active, frozen)
    if decide is not None and pend.size:
        decide(pend, c.depth)
    area_leak = np.zeros(n)
    if pend.size:
        a = level_set_area(pend.g_lo, pend.g_hi, pend.lo, pend.hi, dom_w)
        np.add.at(c.area_total, pend.owner, a * disturbance_share(p, pend.w_lo, pend.w_hi, cols))
        # the leak is the area where the condition fails for *some* disturbance: each pending
        # leaf counts its whole area (an upper estimate when W is split), at most the cell's
        np.add.at(area_leak, pend.owner, a)
        area_leak = np.minimum(area_leak, c.area_total)
    return Refinement(c.leaves, c.depth, c.exhausted, c.lie_worst, c.area_total, area_leak, pend)


def leak_hulls(pend: Leaves, n: int) -> tuple[F64, F64]:
    """Per cell, the hull of its pending leaves (NaN for cells with none)."""
    d = pend.lo.shape[1]
    leak_lo = np.full((n, d), np.nan)
    leak_hi = np.full((n, d), np.nan)
    if pend.size:
        unc = np.zeros(n, dtype=bool)
        unc[pend.owner] = True
        leak_lo[unc] = np.inf
        leak_hi[unc] = -np.inf
        np.minimum.at(leak_lo, pend.owner, pend.lo)
        np.maximum.at(leak_hi, pend.owner, pend.hi)
    return leak_lo, leak_hi
