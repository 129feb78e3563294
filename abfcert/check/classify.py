"""Step 1 of the cell pipeline: the sign of B on each cell, coarse to fine.

Blocks of 4, then 2 cells per edge, aligned to the global grid, are bounded first; every cell
of a block whose B bounds exclude 0 takes the block's sign (B has that sign on the whole
block, so on the cell). Only cells in undecided blocks are bounded themselves. A cell's status
depends on the cell and its fixed global blocks only, never on the chunk.
"""

from __future__ import annotations

import numpy as np

from abfcert.check.bounds import value_bounds
from abfcert.check.grid import Grid
from abfcert.check.problem import Problem
from abfcert.check.settings import Settings
from abfcert.check.status import BOUNDARY, INSIDE, OUTSIDE
from abfcert.interval.rounding import F64

BLOCK_LEVELS = (4, 2)
"""Cells per block edge of the coarse levels. Measured on a paper-size candidate: blocks of 16
or 8 cells stay undecided ~75 % of the time (useless), blocks of 4 and 2 decide ~55 % and
~85 %; the two levels cut the number of cells bounded individually to ~20 %."""


def _block_bounds(
    p: Problem, grid: Grid, s: Settings, multi: np.ndarray, size: np.ndarray
) -> tuple[F64, F64, np.ndarray]:
    """B bounds over the distinct blocks of edge ``size`` holding the cells ``multi``, and
    each cell's block number.

    The distinct blocks are found by counting, not sorting: a cell's block has the flat index
    ``ravel(multi // size)`` in the grid of blocks, whose C order is the C order of the blocks'
    first cells, so the blocks come out in the same (ascending) order a sort would give, in
    O(cells + the span of block numbers the cells touch) work (at 5-D a sort of every cell's
    block key was most of the classification's time)."""
    shape = np.array(grid.shape)
    block_shape = tuple(int(v) for v in -(-shape // size))
    flat_block = np.ravel_multi_index(tuple((multi // size).T), block_shape)
    first = int(flat_block.min()) if flat_block.size else 0
    present = np.bincount(flat_block - first) > 0  # over the chunk's span of blocks only
    uniq = np.flatnonzero(present) + first
    number = np.cumsum(present) - 1  # block flat index - first -> its rank among the present
    inv = number[flat_block - first]
    keys = np.stack(np.unravel_index(uniq, block_shape), axis=1) * size
    stop = np.minimum(keys + size, shape)
    k_lo = np.stack([grid.edges[i][keys[:, i]] for i in range(grid.n_dims)], axis=1)
    k_hi = np.stack([grid.edges[i][stop[:, i]] for i in range(grid.n_dims)], axis=1)
    v_lo, v_hi = value_bounds(p, k_lo, k_hi, tight=s.tight)
    return v_lo, v_hi, inv.reshape(-1)


def classify(p: Problem, grid: Grid, s: Settings, index: np.ndarray) -> tuple[np.ndarray, F64, F64]:
    """Status OUTSIDE / INSIDE / BOUNDARY per cell, and B bounds for the cells bounded
    individually (NaN for the others, which are never boundary candidates)."""
    n = index.size
    status = np.full(n, 255, dtype=np.uint8)
    b_lo = np.full(n, np.nan)
    b_hi = np.full(n, np.nan)
    multi = np.stack(grid.multi_index(index), axis=1)
    shape = np.array(grid.shape)
    todo = np.arange(n)
    for f in BLOCK_LEVELS:
        if todo.size == 0:
            break
        size = np.minimum(f, shape)
        if (size <= 1).all():
            continue
        v_lo, v_hi, inv = _block_bounds(p, grid, s, multi[todo], size)
        out = v_hi[inv] < 0
        ins = v_lo[inv] > 0
        status[todo[out]] = OUTSIDE
        status[todo[ins]] = INSIDE
        todo = todo[~(out | ins)]
    if todo.size:
        lo, hi = grid.boxes(index[todo])
        c_lo, c_hi = value_bounds(p, lo, hi, tight=s.tight)
        status[todo] = np.where(c_hi < 0, OUTSIDE, np.where(c_lo > 0, INSIDE, BOUNDARY))
        b_lo[todo], b_hi[todo] = c_lo, c_hi
    return status, b_lo, b_hi
