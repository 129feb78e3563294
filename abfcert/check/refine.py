"""Step 3 of the cell pipeline: refinement of the boundary cells the Lie bound did not certify.

A pending leaf is split into its 2^d children (tiling it exactly); children whose B bounds
exclude 0 drop out (``{B = 0}`` does not meet them); the others get their own Lie bound, and
those that certify are done. A cell is certified when none of its leaves is left pending.
Refinement stops at ``depth`` levels, or for a cell whose next split would exceed
``max_leaves_per_cell`` (its leaves are kept whole).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abfcert.check.bounds import LeafBounds, leaf_bounds, value_bounds
from abfcert.check.condition import certifies
from abfcert.check.geometry import level_set_area
from abfcert.check.grid import split, split_mask
from abfcert.check.problem import Problem
from abfcert.check.settings import Settings
from abfcert.interval.rounding import F64


@dataclass(frozen=True)
class Leaves:
    """Pending leaves: the cell (row) each belongs to, its box, Lie lower bound and gradient."""

    owner: np.ndarray
    lo: F64
    hi: F64
    lie: F64
    g_lo: F64
    g_hi: F64

    @property
    def size(self) -> int:
        return int(self.owner.size)

    def take(self, rows: np.ndarray) -> Leaves:
        return Leaves(
            self.owner[rows],
            self.lo[rows],
            self.hi[rows],
            self.lie[rows],
            self.g_lo[rows],
            self.g_hi[rows],
        )

    @staticmethod
    def of(owner: np.ndarray, lo: F64, hi: F64, lb: LeafBounds) -> Leaves:
        return Leaves(owner, lo, hi, lb.lie_lo, lb.g_lo, lb.g_hi)

    @staticmethod
    def concat(a: Leaves, b: Leaves) -> Leaves:
        return Leaves(
            *(np.concatenate([getattr(a, f), getattr(b, f)]) for f in Leaves.__dataclass_fields__)
        )


@dataclass(frozen=True)
class Refinement:
    """Per boundary cell: leaves examined, worst Lie lower bound over its final leaves (inf when
    they all dropped out), the level-set area of all its final leaves and of its pending ones;
    and the leaves left pending (uncertified)."""

    leaves: np.ndarray
    lie_worst: F64
    area_total: F64
    area_leak: F64
    pending: Leaves


def refine(p: Problem, s: Settings, lo: F64, hi: F64, lb: LeafBounds) -> Refinement:
    """Refine the boundary cells ``lo, hi`` (their bounds ``lb``) as the module doc says."""
    n = lo.shape[0]
    dom_w = p.domain_hi - p.domain_lo
    area_total = np.zeros(n)
    lie_worst = lb.lie_lo.copy()
    leaves = np.ones(n, dtype=np.int64)
    ok0 = certifies(p, lb, s.tau)
    area_total[ok0] = level_set_area(lb.g_lo[ok0], lb.g_hi[ok0], lo[ok0], hi[ok0], dom_w)
    rows = np.nonzero(~ok0)[0]
    pend = Leaves(rows, lo[rows], hi[rows], lb.lie_lo[rows], lb.g_lo[rows], lb.g_hi[rows])
    depth = 0 if s.near_boundary_only else s.depth
    for _ in range(depth):
        if pend.size == 0:
            break
        ch_lo, ch_hi, _ = split(pend.lo, pend.hi)
        k = ch_lo.shape[0] // pend.size
        parent = np.repeat(pend.owner, k)
        real = split_mask(ch_lo, ch_hi)
        # over budget: keep the parent's leaves as they are instead of splitting them
        counts = np.bincount(pend.owner, minlength=n)
        over = (counts * k + leaves > s.max_leaves_per_cell)[pend.owner]
        kept = pend.take(np.nonzero(over)[0])
        real &= ~np.repeat(over, k)
        lie_worst[np.unique(pend.owner[~over])] = np.inf  # refined: worst over the new leaves
        ch_lo, ch_hi, parent = ch_lo[real], ch_hi[real], parent[real]
        vb_lo, vb_hi = value_bounds(p, ch_lo, ch_hi, tight=s.tight)
        crossing = ~((vb_hi < 0) | (vb_lo > 0))  # NaN bounds prove nothing: kept
        ch_lo, ch_hi, parent = ch_lo[crossing], ch_hi[crossing], parent[crossing]
        leaves += np.bincount(parent, minlength=n)
        clb = leaf_bounds(p, ch_lo, ch_hi, tight=s.tight)
        good = certifies(p, clb, s.tau)
        np.add.at(
            area_total,
            parent[good],
            level_set_area(clb.g_lo[good], clb.g_hi[good], ch_lo[good], ch_hi[good], dom_w),
        )
        bad = np.nonzero(~good)[0]
        children = Leaves.of(parent, ch_lo, ch_hi, clb).take(bad)
        pend = Leaves.concat(children, kept)
        np.minimum.at(lie_worst, parent, clb.lie_lo)
        if kept.size:
            break
    area_leak = np.zeros(n)
    if pend.size:
        a = level_set_area(pend.g_lo, pend.g_hi, pend.lo, pend.hi, dom_w)
        np.add.at(area_total, pend.owner, a)
        np.add.at(area_leak, pend.owner, a)
    return Refinement(leaves, lie_worst, area_total, area_leak, pend)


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
