"""Run row-wise bound computations on a fixed number of rows.

BLAS kernels may round a row differently depending on how many rows a product has. Every bound
computation is therefore called on blocks of exactly ``BATCH_ROWS`` rows (the tail padded with
copies of a real row and dropped afterwards), so a cell's bounds do not depend on how the cells
around it were chunked.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from abfcert.interval.rounding import F64

BATCH_ROWS = 256


def map_fixed_batches(
    fn: Callable[..., tuple[F64, ...]],
    arrays: Sequence[F64],
    *,
    rows: int = BATCH_ROWS,
) -> tuple[F64, ...]:
    """``fn(*[a[block] for a in arrays])`` over blocks of exactly ``rows`` rows, concatenated."""
    n = arrays[0].shape[0]
    if any(a.shape[0] != n for a in arrays):
        raise ValueError("all arrays must have the same number of rows")
    if n == 0:
        return fn(*arrays)
    pad = (-n) % rows
    if pad:
        arrays = [np.concatenate([a, np.repeat(a[:1], pad, axis=0)]) for a in arrays]
    outs: list[list[F64]] | None = None
    for start in range(0, n + pad, rows):
        res = fn(*[a[start : start + rows] for a in arrays])
        if outs is None:
            outs = [[] for _ in res]
        for acc, r in zip(outs, res, strict=True):
            acc.append(r)
    assert outs is not None
    return tuple(np.concatenate(acc)[:n] for acc in outs)
