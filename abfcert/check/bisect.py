"""Proving a property of boxes by bisection: the loop that enclosure, separation, the γ form
inside {B ≥ 0} and the hidden-state faces share.

Each box is tested; boxes where the test fails are split into their 2^d children (tiling
them exactly, see :mod:`abfcert.check.grid`), and the children are tested, up to ``depth``
levels. A box is proved when every one of its final leaves passes. A NaN bound fails its test
(every test is written as "the bound is strictly on the good side")."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from abfcert.check.grid import split, split_mask
from abfcert.interval.rounding import F64

Test = Callable[[F64, F64], tuple[np.ndarray, F64 | None]]
"""``test(lo, hi) -> (passes, score)``: per leaf, whether the property is proved and, when
asked for, the bound that decided it (e.g. the upper bound of B)."""


@dataclass(frozen=True)
class Proof:
    failed: np.ndarray  # indices of the input boxes not proved
    worst: F64 | None  # per input box, the worst score over its final leaves


def prove_by_bisection(
    lo: F64,
    hi: F64,
    test: Test,
    *,
    depth: int,
    worst: Literal["max", "min"] | None = None,
) -> Proof:
    n = lo.shape[0]
    if n == 0:
        return Proof(np.empty(0, dtype=np.int64), np.empty(0) if worst else None)
    owner = np.arange(n)
    best = None
    if worst is not None:
        best = np.full(n, -np.inf if worst == "max" else np.inf)
    for level in range(depth + 1):
        ok, score = test(lo, hi)
        ok = np.asarray(ok, dtype=bool)
        if best is not None and score is not None:
            # a box's worst score is taken over its current leaves only
            best[np.unique(owner)] = -np.inf if worst == "max" else np.inf
            reduce = np.maximum if worst == "max" else np.minimum
            s = np.where(np.isnan(score), np.inf if worst == "max" else -np.inf, score)
            reduce.at(best, owner, s)
        bad = ~ok
        if not bad.any() or level == depth:
            owner = owner[bad]
            break
        c_lo, c_hi, _ = split(lo[bad], hi[bad])
        k = c_lo.shape[0] // int(bad.sum())
        c_owner = np.repeat(owner[bad], k)
        real = split_mask(c_lo, c_hi)
        owner, lo, hi = c_owner[real], c_lo[real], c_hi[real]
    return Proof(np.unique(owner), best)
