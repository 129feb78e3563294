"""Which grid cells a box meets, exactly in floating point.

Cell k along a dimension with edges ``e_0 < … < e_n`` is the closed interval
``[e_k, e_{k+1}]`` (:class:`abfcert.check.grid.Grid`). A closed box ``[a, b]`` meets cell k iff
``e_k ≤ b`` and ``e_{k+1} ≥ a``, so the cells it meets are ``k_lo … k_hi`` with

    k_lo = #{k ≥ 1 : e_k < a}   (the first cell whose upper edge is ≥ a),
    k_hi = #{k ≤ n−1 : e_k ≤ b}  (the last cell whose lower edge is ≤ b),

computed with exact float comparisons (``searchsorted``). A box with ``a < e_0`` or
``b > e_n`` (or a NaN bound) leaves the domain: it is reported as such and its range is clipped.

*Strict* footprints drop the cells a box only touches on a face: for ``a < b`` the cells with
``e_k < b`` and ``e_{k+1} > a``, i.e. ``k_lo = #{k ≥ 1 : e_k ≤ a}``, ``k_hi = #{k ≤ n−1 :
e_k < b}``. Every point of the box still lies in one of them (a point on an edge ``e_j = a``
lies in cell j, one on ``e_j = b`` in cell j − 1), which is all that propagating a *point*
(the state at the next sampling instant) needs; deciding whether a *path* touches a cell needs
the closed footprint. A degenerate side ``a = b`` keeps the closed range.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abfcert.check.grid import Grid
from abfcert.interval.rounding import F64

INDEX = np.int32


@dataclass(frozen=True)
class Footprint:
    """Per box: the index range ``[k_lo, k_hi]`` per dimension of the cells it meets (clipped
    to the grid) and whether it leaves the domain."""

    k_lo: np.ndarray
    k_hi: np.ndarray
    leaves: np.ndarray


def footprint(grid: Grid, lo: F64, hi: F64, *, strict: bool = False) -> Footprint:
    """The cells met by each closed box ``[lo, hi]`` (rows), or with ``strict`` the cells whose
    interior it meets (see the module doc)."""
    n, d = lo.shape
    k_lo = np.empty((n, d), dtype=INDEX)
    k_hi = np.empty((n, d), dtype=INDEX)
    leaves = ~(np.isfinite(lo).all(axis=1) & np.isfinite(hi).all(axis=1))
    for i, e in enumerate(grid.edges):
        a, b = lo[:, i], hi[:, i]
        leaves |= (a < e[0]) | (b > e[-1]) | ~(a <= b)
        inner = e[1:-1]
        a0, b0 = np.nan_to_num(a), np.nan_to_num(b)
        closed_lo = np.searchsorted(inner, a0, side="left")
        closed_hi = np.searchsorted(inner, b0, side="right")
        if strict:
            wide = a0 < b0
            k_lo[:, i] = np.where(wide, np.searchsorted(inner, a0, side="right"), closed_lo)
            k_hi[:, i] = np.where(wide, np.searchsorted(inner, b0, side="left"), closed_hi)
        else:
            k_lo[:, i], k_hi[:, i] = closed_lo, closed_hi
    return Footprint(k_lo, k_hi, np.asarray(leaves, dtype=bool))
