"""The claimed condition on a leaf, and the γ form's interior check.

Boundary form (the paper): ``L_f B > τ`` on the boundary cells. γ form:
``L_f B + γB > τ`` on every cell of ``{B ≥ 0} ∩ D``; from lower bounds,
``L_f B + γB ≥ lie_lo + γ·b_lo`` (γ > 0)."""

from __future__ import annotations

import numpy as np

from abfcert.check.bisect import prove_by_bisection
from abfcert.check.bounds import LeafBounds, leaf_bounds
from abfcert.check.grid import Grid
from abfcert.check.problem import Problem
from abfcert.check.settings import Settings
from abfcert.interval.rounding import F64


def certifies(p: Problem, lb: LeafBounds, tau: float) -> np.ndarray:
    """Per leaf, whether the claimed condition is proved (NaN bounds prove nothing)."""
    if p.gamma is None:
        return lb.lie_lo > tau
    with np.errstate(invalid="ignore"):
        total = lb.lie_lo + p.gamma * lb.b_lo
    return np.where(np.isnan(total), False, total > tau)


def lie_enough(p: Problem, s: Settings) -> float | None:
    """The Lie lower bound above which a leaf is certified whatever its other bounds (the
    boundary condition: τ), so a tighter Lie bound need not be computed there; None for the γ
    form, whose test also reads B."""
    return s.tau if p.gamma is None else None


def interior_failures(
    p: Problem, grid: Grid, s: Settings, cells: np.ndarray
) -> tuple[int, np.ndarray]:
    """γ form only: cells proved inside where ``L_f B + γB > τ`` could not be proved (after
    refinement). Returns their number and the first few indices."""
    if p.gamma is None or cells.size == 0:
        return 0, np.empty(0, dtype=np.int64)
    lo, hi = grid.boxes(cells)

    def holds(a: F64, b: F64) -> tuple[np.ndarray, F64]:
        lb = leaf_bounds(p, a, b, tight=s.tight, lie=s.lie_bound, monotone=s.monotone_controls)
        return certifies(p, lb, s.tau), lb.lie_lo

    def fails_at_centre(a: F64, b: F64) -> np.ndarray:
        """``L_f B + γB < τ`` proved at a point for every disturbance (upper bounds)."""
        c = 0.5 * a + 0.5 * b
        lb = leaf_bounds(p, c, c, tight=s.tight, lie=s.lie_bound, monotone=s.monotone_controls)
        assert p.gamma is not None
        with np.errstate(invalid="ignore"):
            return np.asarray(lb.lie_hi + p.gamma * lb.b_hi < s.tau)

    failed = prove_by_bisection(
        lo, hi, holds, depth=s.depth, max_leaves=s.max_leaves_per_cell, refute=fails_at_centre
    ).failed
    return int(failed.size), cells[failed[:100]]
