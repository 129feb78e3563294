"""Leaking regions: connected components of the uncertified cells (cells touching at a face,
an edge or a corner are connected), each with its bounding box (the hull of its uncertified
leaves), share of the boundary, worst Lie lower bound, and whether it holds a proven violation."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from abfcert.interval.rounding import F64


@dataclass(frozen=True)
class Region:
    cells: np.ndarray  # flat indices
    box_lo: F64
    box_hi: F64
    worst: float | None
    proven: bool
    witness_cell: int | None


def components(flat: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """Component label per cell (labels are the smallest flat index in the component)."""
    if flat.size == 0:
        return np.empty(0, dtype=np.int64)
    order = np.argsort(flat)
    cells = flat[order]
    idx = np.stack(np.unravel_index(cells, shape), axis=1)
    labels = cells.copy()
    offsets = [o for o in itertools.product((-1, 0, 1), repeat=len(shape)) if any(o)]
    dims = np.array(shape)
    while True:
        changed = False
        for off in offsets:
            nb = idx + np.array(off)
            valid = ((nb >= 0) & (nb < dims)).all(axis=1)
            nb_flat = np.ravel_multi_index(tuple(np.where(valid[:, None], nb, 0).T), shape)
            pos = np.searchsorted(cells, nb_flat)
            pos = np.minimum(pos, cells.size - 1)
            present = valid & (cells[pos] == nb_flat)
            cand = np.where(present, labels[pos], labels)
            better = cand < labels
            if better.any():
                labels = np.minimum(labels, cand)
                changed = True
        if not changed:
            break
    out = np.empty_like(labels)
    out[order] = labels
    return out


def leaking_regions(
    flat: np.ndarray,
    shape: tuple[int, ...],
    leak_lo: F64,
    leak_hi: F64,
    lie_lo: F64,
    violation: np.ndarray,
) -> list[Region]:
    """Regions sorted by size (largest first), then by their first cell."""
    labels = components(flat, shape)
    regions = []
    for lab in np.unique(labels):
        m = labels == lab
        worst_vals = lie_lo[m][np.isfinite(lie_lo[m])]
        vio = np.nonzero(m & violation)[0]
        regions.append(
            Region(
                cells=flat[m],
                box_lo=np.nanmin(leak_lo[m], axis=0),
                box_hi=np.nanmax(leak_hi[m], axis=0),
                worst=float(worst_vals.min()) if worst_vals.size else None,
                proven=bool(vio.size),
                witness_cell=int(flat[vio[0]]) if vio.size else None,
            )
        )
    regions.sort(key=lambda r: (-r.cells.size, int(r.cells.min())))
    return regions
