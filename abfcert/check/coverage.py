"""Proof that the cell pipeline decided every cell exactly once, whatever ran it.

An engine that loses, repeats or misplaces a task's result (a dropped chunk on a lost worker,
a result delivered twice, out of order or for another task) must never become a certificate
whose counts look complete. The workers' results carry the cells they were computed for (a
chunk's ``index``, the cells a refinement task echoes back), and these checks compare them
with what was asked for before anything is merged into the result.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


class CoverageError(RuntimeError):
    """An engine lost, repeated or misplaced results: an internal error, never a result."""


def _difference(got: np.ndarray, want: np.ndarray) -> str:
    """How ``got`` differs from ``want`` (both flat cell indices), in a few words."""
    u, counts = np.unique(got, return_counts=True)
    missing = np.setdiff1d(want, u).size
    extra = np.setdiff1d(u, want).size
    repeated = int((counts > 1).sum())
    if missing or extra or repeated:
        return f"{missing:,} missing, {repeated:,} repeated, {extra:,} unknown"
    return "out of order"


def every_cell_once(index: np.ndarray, total: int) -> None:
    """The merged chunks' cell indices are exactly ``0, 1, …, total − 1`` in order."""
    want = np.arange(total, dtype=np.int64)
    if index.shape == want.shape and np.array_equal(index, want):
        return
    raise CoverageError(
        f"the cell pipeline did not decide each of the {total:,} cells once "
        f"({_difference(index, want)}); no result was produced"
    )


def each_open_cell_once(
    open_cells: np.ndarray, echoed: Sequence[np.ndarray], statuses: Sequence[np.ndarray]
) -> None:
    """The refinement tasks' echoed cells, in task order, are exactly ``open_cells``, and
    each task returned one decision per cell it was given."""
    got = np.concatenate(echoed) if len(echoed) else np.empty(0, dtype=np.int64)
    sizes_ok = len(echoed) == len(statuses) and all(
        c.shape == s.shape for c, s in zip(echoed, statuses, strict=True)
    )
    if sizes_ok and got.shape == open_cells.shape and np.array_equal(got, open_cells):
        return
    what = (
        _difference(got, open_cells)
        if sizes_ok
        else "a task returned another number of decisions than it was given cells"
    )
    raise CoverageError(
        f"the refinement did not refine each of the {open_cells.size:,} open cells once "
        f"({what}); no result was produced"
    )
