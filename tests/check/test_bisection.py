"""Proving a property of boxes by bisection (:mod:`abfcert.check.bisect`) on flat boxes: a
box of zero width in some dimension (a face, as where a cell meets a set on its edge) is
bisected in the others, and never called proved because its children were dropped."""

from __future__ import annotations

import numpy as np

from abfcert.check.bisect import prove_by_bisection


def _below_half(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, None]:
    """Holds on a box lying in y < 0.5, and is only ever proved on such leaves."""
    return hi[:, 1] < 0.5, None


def test_a_flat_box_that_crosses_the_line_is_not_proved() -> None:
    lo, hi = np.array([[0.6, 0.0]]), np.array([[0.6, 1.0]])
    proof = prove_by_bisection(lo, hi, _below_half, depth=6)
    assert proof.failed.tolist() == [0] and proof.leaves[0] > 1


def _narrow(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, None]:
    """Holds on a box at most 0.25 wide in y."""
    return hi[:, 1] - lo[:, 1] <= 0.25, None


def test_a_flat_box_is_proved_by_its_genuine_children() -> None:
    lo, hi = np.array([[0.6, 0.0]]), np.array([[0.6, 1.0]])
    proof = prove_by_bisection(lo, hi, _narrow, depth=6)
    assert proof.failed.size == 0 and proof.leaves[0] == 1 + 2 + 4  # halved in y only


def test_a_point_is_its_own_only_leaf() -> None:
    lo = hi = np.array([[0.2, 0.7]])
    proof = prove_by_bisection(lo, hi, _below_half, depth=6)
    assert proof.failed.tolist() == [0] and proof.leaves[0] == 7  # one leaf a level, no copies
