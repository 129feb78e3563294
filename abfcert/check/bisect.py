"""Proving a property of boxes by bisection: the loop that enclosure, separation, the γ form
inside {B ≥ 0} and the hidden-state faces share.

Each box is tested; a box whose test fails is split into its 2^d children (tiling it exactly,
see :mod:`abfcert.check.grid`) and the children are tested, level after level. A box is
**proved** when every one of its final leaves passes. It stops early, as **refuted**, when the
optional ``refute`` test proves the property false somewhere in one of its leaves (a point
where the opposite sign is established by interval evaluation): refining it further could
only waste time. And it stops, **unproved**, when its next split would exceed ``max_leaves``
leaves examined, when its failing leaves' scores have overflowed for FUTILE_LEVELS levels, or
at ``depth`` levels. A NaN bound fails its test (every test is written as
"the bound is strictly on the good side") and never refutes.

Boxes are processed in groups of ``group`` so that memory stays bounded by ``group ×
max_leaves`` leaves; a box's result depends on that box only, never on its group.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from abfcert.check.grid import split
from abfcert.interval.rounding import F64

Test = Callable[[F64, F64], tuple[np.ndarray, F64 | None]]
"""``test(lo, hi) -> (passes, score)``: per leaf, whether the property is proved and, when
asked for, the bound that decided it (e.g. the upper bound of B)."""

Refute = Callable[[F64, F64], np.ndarray]
"""``refute(lo, hi) -> mask``: per leaf, whether the property is proved *false* in it."""

FUTILE_LEVELS = 2
"""A box stops once this many successive levels left all its failing leaves with a non-finite
score (an overflowed bound)."""

LEAVES_IN_MEMORY = 1 << 20
"""Leaves held at once by one group of boxes (a few hundred MB at most in 5-D)."""


@dataclass(frozen=True)
class Proof:
    failed: np.ndarray  # indices of the input boxes not proved (refuted ones included)
    worst: F64 | None  # per input box, the worst score over its final leaves
    refuted: np.ndarray  # indices of the input boxes proved to violate the property
    leaves: np.ndarray  # per input box, the leaves examined


def _group(
    lo: F64,
    hi: F64,
    test: Test,
    refute: Refute | None,
    depth: int,
    max_leaves: int,
    worst: Literal["max", "min"] | None,
) -> tuple[np.ndarray, F64 | None, np.ndarray, np.ndarray]:
    n = lo.shape[0]
    owner = np.arange(n)
    bad_sign = np.inf if worst == "max" else -np.inf
    best = None if worst is None else np.full(n, -bad_sign)
    refuted = np.zeros(n, dtype=bool)
    failed = np.zeros(n, dtype=bool)
    leaves = np.zeros(n, dtype=np.int64)
    futile = np.zeros(n, dtype=np.int8)
    k = 1 << lo.shape[1]
    for level in range(depth + 1):
        leaves += np.bincount(owner, minlength=n)
        ok, score = test(lo, hi)
        ok = np.asarray(ok, dtype=bool)
        if best is not None and score is not None:
            # a box's worst score is taken over its current leaves only
            best[np.unique(owner)] = -bad_sign
            reduce = np.maximum if worst == "max" else np.minimum
            reduce.at(best, owner, np.where(np.isnan(score), bad_sign, score))
        bad = ~ok
        if refute is not None and bad.any():
            hit = np.zeros(ok.size, dtype=bool)
            hit[bad] = refute(lo[bad], hi[bad])
            refuted[owner[hit]] = True
        bad &= ~refuted[owner]  # a refuted box is done: it fails
        counts = np.bincount(owner[bad], minlength=n)
        if score is not None:  # every failing leaf's bound overflowed: halving will not help
            finite = np.bincount(owner[bad], np.isfinite(score[bad]), minlength=n) > 0
            futile = np.where((counts > 0) & ~finite, futile + 1, 0).astype(np.int8)
        over = (leaves + counts * k > max_leaves) & (counts > 0) | (futile >= FUTILE_LEVELS)
        stop = bad & over[owner] if level < depth else bad
        failed[owner[stop]] = True
        bad &= ~stop
        if not bad.any():
            break
        c_lo, c_hi, real = split(lo[bad], hi[bad])
        c_owner = np.repeat(owner[bad], k)
        owner, lo, hi = c_owner[real], c_lo[real], c_hi[real]
    failed |= refuted
    return np.nonzero(failed)[0], best, np.nonzero(refuted)[0], leaves


def prove_by_bisection(
    lo: F64,
    hi: F64,
    test: Test,
    *,
    depth: int,
    max_leaves: int = 4096,
    worst: Literal["max", "min"] | None = None,
    refute: Refute | None = None,
) -> Proof:
    """Prove ``test`` on every box (rows of lo/hi); see the module doc."""
    n = lo.shape[0]
    if n == 0:
        empty = np.empty(0, dtype=np.int64)
        return Proof(empty, np.empty(0) if worst else None, empty, empty)
    group = max(1, LEAVES_IN_MEMORY // max(1, max_leaves))
    failed, refuted, leaves, bests = [], [], [], []
    for a in range(0, n, group):
        f, b, r, lv = _group(
            lo[a : a + group], hi[a : a + group], test, refute, depth, max_leaves, worst
        )
        failed.append(f + a)
        refuted.append(r + a)
        leaves.append(lv)
        if b is not None:
            bests.append(b)
    return Proof(
        np.concatenate(failed),
        np.concatenate(bests) if bests else None,
        np.concatenate(refuted),
        np.concatenate(leaves),
    )
