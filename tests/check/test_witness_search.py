"""The counterexample search: which leaves it tries, and finding a zero that its sample points
miss. On the thin-margin leak (test_thin_margins): the zero of B on the x-axis is at r, and
the leak is around (r, 0)."""

from __future__ import annotations

import numpy as np
import pytest
from builders import to_bytes
from scipy.optimize import brentq
from test_thin_margins import level_rho, lie, thin_candidate

import abfcert.check.cells as cells
from abfcert.check.bounds import disturbance_boxes, leaf_bounds
from abfcert.check.problem import Problem, compile_candidate
from abfcert.check.refine import Leaves
from abfcert.check.settings import Settings
from abfcert.check.status import UNDECIDED, VIOLATION
from abfcert.check.witness import _locate_roots, float_sign_change, sample_points
from abfcert.schema import load_candidate


@pytest.fixture(scope="module")
def leak() -> tuple[Problem, float]:
    rho = level_rho(-1e-4)
    p = compile_candidate(load_candidate(to_bytes(thin_candidate(rho))))
    r = brentq(lambda t: lie(t, 0.0) + 1e-4, 0.9, 1.1, xtol=1e-15)
    return p, r


def _leaves(
    p: Problem, boxes: list[tuple[list[float], list[float]]], lie_lo: list[float]
) -> Leaves:
    lo = np.array([b[0] for b in boxes])
    hi = np.array([b[1] for b in boxes])
    lb = leaf_bounds(p, lo, hi)
    none = np.empty((len(boxes), 0))  # continuous loop: no hold-period enclosures
    return Leaves(
        np.zeros(len(boxes), dtype=np.int64),
        lo,
        hi,
        *disturbance_boxes(p, len(boxes)),
        np.array(lie_lo),
        lb.g_lo,
        lb.g_hi,
        none,
        none,
        none,
    )


def _two_leaves(p: Problem, r: float) -> Leaves:
    """One cell, two pending leaves: the first (given the smaller Lie bound) lies wholly
    outside {B ≥ 0} although close to it, the second straddles the leak at (r, 0)."""
    outside = ([r + 0.001, -0.01], [r + 0.02, 0.01])
    straddling = ([r - 0.01, -0.01], [r + 0.01, 0.01])
    return _leaves(p, [outside, straddling], [-1.0, -0.5])


def test_leaves_where_b_changes_sign_are_searched_first(leak: tuple[Problem, float]) -> None:
    p, r = leak
    pend = _two_leaves(p, r)
    assert list(float_sign_change(p, pend.lo, pend.hi)) == [False, True]
    assert list(cells.searched_leaves(p, pend, 1)) == [1]
    assert list(cells.searched_leaves(p, pend, 2)) == [1, 0]


def test_a_cell_whose_lowest_leaf_misses_the_zero_is_still_a_proven_violation(
    leak: tuple[Problem, float], monkeypatch: pytest.MonkeyPatch
) -> None:
    p, r = leak
    pend = _two_leaves(p, r)
    s = Settings(witness_leaves=1)
    assert cells.prove_violations(p, s, pend, 1).status[0] == VIOLATION
    # the old strategy (the lowest Lie bound only) finds nothing: this test can fail
    monkeypatch.setattr(cells, "float_sign_change", lambda p, lo, hi: np.zeros(lo.shape[0], bool))
    assert cells.prove_violations(p, s, pend, 1).status[0] == UNDECIDED


def test_a_zero_between_the_sample_points_is_found_along_the_gradient(
    leak: tuple[Problem, float],
) -> None:
    """A leaf that {B ≥ 0} enters only as a sliver along the middle of its left edge (the
    disc's boundary bulges 1e-6 into it): B < 0 at every sample point, yet B has a zero in
    the leaf. Newton steps along ∇B from the best sample find it."""
    p, r = leak
    lo, hi = np.array([[r - 1e-6, -0.01]]), np.array([[r + 0.02, 0.01]])
    assert (p.barrier.points(sample_points(lo, hi).reshape(-1, 2)) < 0).all()
    assert p.barrier.points(np.array([[r - 1e-6, 0.0]]))[0] > 0
    x, ok = _locate_roots(p, lo, hi)
    assert ok[0] and abs(p.barrier.points(x)[0]) < 1e-12
    assert (lo <= x).all() and (x <= hi).all()
