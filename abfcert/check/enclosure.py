"""Enclosure: ``B_U < 0`` proved on every cell touching ∂D, so ``{B ≥ 0}`` lies strictly
inside the domain (refined by bisection where a cell's bound fails). Its failure rejects the
candidate and never enters ε."""

from __future__ import annotations

import numpy as np

from abfcert.check.bisect import prove_by_bisection
from abfcert.check.bounds import value_bounds
from abfcert.check.grid import Grid
from abfcert.check.problem import Problem
from abfcert.check.settings import Settings
from abfcert.check.status import OUTSIDE
from abfcert.interval.rounding import F64


def enclosure_failures(
    p: Problem, grid: Grid, s: Settings, index: np.ndarray, status: np.ndarray
) -> tuple[np.ndarray, F64]:
    """The cells of ``index`` touching ∂D without a proof of ``B_U < 0``, and their worst
    upper bound. Cells already proved outside hold."""
    rows = np.nonzero(grid.touches_boundary(index) & (status != OUTSIDE))[0]
    lo, hi = grid.boxes(index[rows])

    def negative(a: F64, b: F64) -> tuple[np.ndarray, F64]:
        _, b_hi = value_bounds(p, a, b, tight=s.tight)
        return b_hi < 0, b_hi

    proof = prove_by_bisection(lo, hi, negative, depth=s.depth, worst="max")
    assert proof.worst is not None
    return index[rows[proof.failed]], proof.worst[proof.failed]
