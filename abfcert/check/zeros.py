"""Proven zeros: a cell provably meets ``{B = 0}`` when interval evaluation of B at two of its
probe points (the centre and the 2^d corners) gives opposite signs — B is continuous, so it
vanishes on the segment between them. ε counts certified cells only when they have one."""

from __future__ import annotations

import numpy as np

from abfcert.check.bounds import point_value_bounds
from abfcert.check.problem import Problem
from abfcert.interval.rounding import F64

PAIR_BASE = 64
"""A probe pair (neg, pos) is recorded as ``neg * PAIR_BASE + pos``."""


def probe_points(lo: F64, hi: F64) -> F64:
    """The centre, then the 2^d corners of each box: shape (N, 1 + 2^d, d)."""
    d = lo.shape[1]
    k = 1 << d
    bits = (np.arange(k)[:, None] >> np.arange(d)[None, :]) & 1
    corners = np.where(bits[None] == 1, hi[:, None, :], lo[:, None, :])
    centre = (0.5 * lo + 0.5 * hi)[:, None, :]
    return np.concatenate([centre, corners], axis=1)


def probe_point(lo: F64, hi: F64, which: int) -> F64:
    """The probe point number ``which`` (0 = centre, 1.. = corners) of each box."""
    return probe_points(lo, hi)[:, which, :]


def proven_zeros(p: Problem, lo: F64, hi: F64) -> tuple[np.ndarray, np.ndarray]:
    """Per box: whether two probe points have provably opposite signs of B, and the pair
    (``neg * PAIR_BASE + pos``, or −1)."""
    n, d = lo.shape
    if n == 0:
        return np.zeros(0, dtype=bool), np.zeros(0, dtype=np.int16)
    pts = probe_points(lo, hi).reshape(-1, d)
    k = 1 + (1 << d)
    # neighbouring cells share corners: bound every distinct point once (rows compared as bytes)
    keys = np.ascontiguousarray(pts).view(np.dtype((np.void, pts.dtype.itemsize * d))).ravel()
    _, first, inv = np.unique(keys, return_index=True, return_inverse=True)
    uniq = pts[first]
    u_lo, u_hi = point_value_bounds(p, uniq)
    inv = inv.reshape(-1)
    v_lo, v_hi = u_lo[inv].reshape(n, k), u_hi[inv].reshape(n, k)
    neg = np.argmin(v_hi, axis=1)
    pos = np.argmax(v_lo, axis=1)
    rows = np.arange(n)
    ok = (v_hi[rows, neg] < 0) & (v_lo[rows, pos] > 0)
    pair = np.where(ok, neg * PAIR_BASE + pos, -1).astype(np.int16)
    return ok, pair
