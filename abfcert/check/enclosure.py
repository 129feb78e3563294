"""Enclosure: ``B_U < 0`` proved on every cell touching ∂D, so ``{B ≥ 0}`` lies strictly
inside the domain (refined by bisection where a cell's bound fails). Its failure rejects the
candidate and never enters ε. A failure is *proven* when interval evaluation at a point of the
cell gives ``B ≥ 0`` there; refinement of that cell stops at once."""

from __future__ import annotations

import numpy as np

from abfcert.check.bisect import prove_by_bisection
from abfcert.check.bounds import point_value_bounds, value_bounds
from abfcert.check.grid import Grid
from abfcert.check.problem import Problem
from abfcert.check.settings import Settings
from abfcert.check.status import OUTSIDE
from abfcert.interval.rounding import F64


def nonnegative_at_centre(p: Problem, lo: F64, hi: F64) -> np.ndarray:
    """Per box: ``B ≥ 0`` proved at its centre (a point of it)."""
    b_lo, _ = point_value_bounds(p, 0.5 * lo + 0.5 * hi)
    return np.asarray(b_lo >= 0)


def negative_at_centre(p: Problem, lo: F64, hi: F64) -> np.ndarray:
    """Per box: ``B < 0`` proved at its centre."""
    _, b_hi = point_value_bounds(p, 0.5 * lo + 0.5 * hi)
    return np.asarray(b_hi < 0)


def enclosure_failures(
    p: Problem, grid: Grid, s: Settings, index: np.ndarray, status: np.ndarray
) -> tuple[np.ndarray, F64, np.ndarray, int]:
    """The cells of ``index`` touching ∂D without a proof of ``B_U < 0``, their worst upper
    bound, those of them where ``B ≥ 0`` was proved at a point, and the boxes bounded. Cells
    already proved outside hold."""
    rows = np.nonzero(grid.touches_boundary(index) & (status != OUTSIDE))[0]
    lo, hi = grid.boxes(index[rows])

    def negative(a: F64, b: F64) -> tuple[np.ndarray, F64]:
        _, b_hi = value_bounds(p, a, b, tight=s.tight)
        return b_hi < 0, b_hi

    proof = prove_by_bisection(
        lo,
        hi,
        negative,
        depth=s.depth,
        max_leaves=s.side_budget,
        worst="max",
        refute=lambda a, b: nonnegative_at_centre(p, a, b),
    )
    assert proof.worst is not None
    failed, refuted = index[rows[proof.failed]], index[rows[proof.refuted]]
    return failed, proof.worst[proof.failed], refuted, int(proof.leaves.sum())
