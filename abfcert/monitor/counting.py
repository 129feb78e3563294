"""Counting marked cells in index boxes in O(2^d) per box: summed-area tables.

For a boolean array M over the grid, ``S[i_1, …, i_d] = Σ_{k < i} M[k]`` (one leading zero
layer per axis). The number of marked cells in the index box ``[lo, hi]`` (inclusive) is the
inclusion–exclusion sum over the 2^d corners
``Σ_{c ∈ {0,1}^d} (−1)^{d − |c|} S[(hi + 1)^c · lo^{1 − c}]``. Integer arithmetic: exact.
"""

from __future__ import annotations

import numpy as np


def summed_area(mask: np.ndarray) -> np.ndarray:
    """The summed-area table of a boolean grid array (shape + 1 per axis, int64)."""
    s = np.zeros(tuple(n + 1 for n in mask.shape), dtype=np.int64)
    inner = tuple(slice(1, None) for _ in mask.shape)
    s[inner] = mask
    for axis in range(mask.ndim):
        np.cumsum(s, axis=axis, out=s)
    return s


def box_counts(table: np.ndarray, k_lo: np.ndarray, k_hi: np.ndarray) -> np.ndarray:
    """Marked cells in each inclusive index box (rows of ``k_lo``, ``k_hi``)."""
    n, d = k_lo.shape
    out = np.zeros(n, dtype=np.int64)
    flat = table.ravel()
    strides = np.array([int(np.prod(table.shape[a + 1 :])) for a in range(d)], dtype=np.int64)
    lo = k_lo.astype(np.int64)
    hi = k_hi.astype(np.int64) + 1
    for corner in range(1 << d):
        take_hi = [(corner >> a) & 1 for a in range(d)]
        idx = np.zeros(n, dtype=np.int64)
        for a in range(d):
            idx += (hi[:, a] if take_hi[a] else lo[:, a]) * strides[a]
        sign = 1 if (d - sum(take_hi)) % 2 == 0 else -1
        out += sign * flat[idx]
    return out
