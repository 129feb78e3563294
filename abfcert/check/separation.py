"""Separation: ``B_U < 0`` on every cell of the unsafe boxes, ``B_L ≥ 0`` on the initial boxes.

Every grid cell that meets a box is checked on its intersection with the box (box edges may
fall mid-cell), refined by bisection within the leaf budget when a bound fails; a cell where
the wrong sign is proved at a point (B ≥ 0 in an unsafe box, B < 0 in an initial box) is a
*proven* failure and is not refined further.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abfcert.check.bisect import prove_by_bisection
from abfcert.check.bounds import value_bounds
from abfcert.check.enclosure import negative_at_centre, nonnegative_at_centre
from abfcert.check.grid import Grid
from abfcert.check.problem import Problem
from abfcert.check.settings import Settings
from abfcert.interval.rounding import F64
from abfcert.schema.common import Box


@dataclass(frozen=True)
class BoxResult:
    index: int
    cells: int
    proved: bool
    failed_cells: int
    worst: float | None  # unsafe: the largest upper bound; initial: the smallest lower bound
    failing: tuple[int, ...] = ()  # flat indices of (at most 100) cells not proved
    proven: int = 0  # cells where the wrong sign of B was proved at a point
    leaves: int = 0  # boxes bounded, refinement included


def full_box(p: Problem, box: Box) -> tuple[list[float], list[float]]:
    """``box`` over every domain dimension: its own bounds on the dimensions it names, the
    domain's on the others."""
    lo = list(p.domain_lo)
    hi = list(p.domain_hi)
    for d, a, b in zip(box.dims, box.lo, box.hi, strict=True):
        i = p.dims.index(d)
        lo[i], hi[i] = a, b
    return lo, hi


def check_box(
    p: Problem,
    grid: Grid,
    s: Settings,
    box: Box,
    index: int,
    *,
    unsafe: bool,
    status: np.ndarray | None = None,
) -> BoxResult:
    """Prove the sign of B on ``box`` cell by cell. Cells the main pass already proved
    outside (for an unsafe box) or inside (for an initial box) hold on their part of the box
    too; the others are bounded on their intersection with the box and refined. The reported
    worst bound is over every cell (the ones already proved bounded once, for the record)."""
    blo, bhi = full_box(p, box)
    all_cells = grid.cells_meeting(blo, bhi)
    done = np.zeros(all_cells.size, dtype=bool)
    if status is not None:
        done = status[all_cells] == (0 if unsafe else 1)
    lo, hi = grid.boxes(all_cells)
    lo = np.maximum(lo, np.array(blo))  # the exact intersection (max/min of floats are exact)
    hi = np.minimum(hi, np.array(bhi))

    def sign_holds(a: F64, b: F64) -> tuple[np.ndarray, F64]:
        v_lo, v_hi = value_bounds(p, a, b, tight=s.tight)
        return (v_hi < 0, v_hi) if unsafe else (v_lo >= 0, v_lo)

    def wrong_sign(a: F64, b: F64) -> np.ndarray:
        return nonnegative_at_centre(p, a, b) if unsafe else negative_at_centre(p, a, b)

    todo = np.nonzero(~done)[0]
    proof = prove_by_bisection(
        lo[todo],
        hi[todo],
        sign_holds,
        depth=s.depth,
        max_leaves=s.side_budget,
        worst="max" if unsafe else "min",
        refute=wrong_sign,
    )
    scores = [] if proof.worst is None else [proof.worst]
    if done.any():
        scores.append(sign_holds(lo[done], hi[done])[1])
    w = None
    if all_cells.size and scores:
        every = np.concatenate(scores)
        every = np.where(np.isnan(every), np.inf if unsafe else -np.inf, every)
        w = float(every.max() if unsafe else every.min())
    failed = proof.failed.size
    failing = tuple(int(c) for c in all_cells[todo[proof.failed[:100]]])
    leaves = int(proof.leaves.sum()) + int(done.sum())
    return BoxResult(
        index,
        int(all_cells.size),
        failed == 0,
        int(failed),
        w,
        failing,
        int(proof.refuted.size),
        leaves,
    )


def sample_share(p: Problem, points: F64, *, inside: bool) -> float | None:
    """Share of sample points with B ≥ 0 (inside) or B < 0 (outside), by float evaluation
    (a statistic, not a proof)."""
    if points.shape[0] == 0:
        return None
    b = p.barrier.points(points)
    return float(np.mean(b >= 0) if inside else np.mean(b < 0))
