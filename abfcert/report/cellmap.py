"""The certificate's per-cell decisions as an array over the grid, for plotting.

Cells are in C order over ``grid.dims``; cell k along dimension i spans
``[e_k, e_{k+1}]`` with the checker's own float edges (:class:`abfcert.check.grid.Grid`).
Codes: 0 outside, 1 inside, 2 certified, 3 undecided, 4 violation. Downsampling keeps the
*most severe* code of each block (the codes are ordered by severity for boundary cells), so a
leak never disappears from a downsampled picture.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abfcert.check.cells import CERTIFIED, INSIDE, OUTSIDE, UNDECIDED, VIOLATION
from abfcert.check.grid import Grid
from abfcert.check.run import decode_decisions
from abfcert.errors import InputError
from abfcert.schema.certificate import Predicate

NOT_A_CELL = 255
LEAKING = (UNDECIDED, VIOLATION)

__all__ = [
    "CERTIFIED",
    "INSIDE",
    "LEAKING",
    "NOT_A_CELL",
    "OUTSIDE",
    "UNDECIDED",
    "VIOLATION",
    "CellMap",
    "block_max",
    "coarse_edges",
]


@dataclass(frozen=True)
class CellMap:
    dims: tuple[str, ...]
    edges: tuple[np.ndarray, ...]
    status: np.ndarray  # uint8, shape = cells per dimension

    @staticmethod
    def from_predicate(pred: Predicate) -> CellMap:
        g = pred.grid
        try:
            flat = decode_decisions(pred.decisions, g.total)
        except Exception as exc:  # zlib, base64: a damaged field, not a crash
            raise InputError(
                f"cannot decode the per-cell decisions ({exc})", field="decisions"
            ) from None
        if flat.size != g.total or g.total != int(np.prod(g.cells)):
            raise InputError(
                f"decisions hold {flat.size} cells, the grid has {g.total}", field="decisions"
            )
        if flat.size and int(flat.max()) > VIOLATION:
            raise InputError(f"unknown cell code {int(flat.max())}", field="decisions")
        grid = Grid.build(list(g.lo), list(g.hi), list(g.cells))
        return CellMap(tuple(g.dims), grid.edges, flat.reshape(tuple(g.cells)))

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(self.status.shape)

    def centres(self, flat: np.ndarray) -> np.ndarray:
        """Cell centres, shape (N, d), for flat C-order indices."""
        idx = np.unravel_index(flat, self.shape)
        return np.stack([0.5 * (e[k] + e[k + 1]) for e, k in zip(self.edges, idx, strict=True)], 1)

    def index_of(self, axis: int, x: np.ndarray) -> np.ndarray:
        """The cell index along ``axis`` of each coordinate (−1 outside the domain)."""
        e = self.edges[axis]
        k = np.searchsorted(e, x, side="right") - 1
        k = np.where(x == e[-1], e.size - 2, k)
        return np.where((x < e[0]) | (x > e[-1]) | ~np.isfinite(x), -1, k)

    def lookup(self, points: np.ndarray) -> np.ndarray:
        """The code of the cell holding each point (rows over ``dims``); NOT_A_CELL outside D."""
        ks = [self.index_of(i, points[:, i]) for i in range(len(self.dims))]
        ok = np.all(np.stack(ks) >= 0, axis=0)
        out = np.full(points.shape[0], NOT_A_CELL, dtype=np.uint8)
        if ok.any():
            out[ok] = self.status[tuple(k[ok] for k in ks)]
        return out

    def plane(self, i: int, j: int, fixed: dict[int, float]) -> np.ndarray:
        """Codes on the layer of cells through ``fixed`` (others' values), shape (n_i, n_j)."""
        sel: list[int | slice] = []
        for a in range(len(self.dims)):
            if a in (i, j):
                sel.append(slice(None))
            else:
                k = int(self.index_of(a, np.array([fixed[a]]))[0])
                sel.append(max(k, 0))
        layer = self.status[tuple(sel)]
        return layer if i < j else layer.T

    def cells_with(self, codes: tuple[int, ...]) -> np.ndarray:
        """Flat indices of the cells whose code is one of ``codes``."""
        return np.flatnonzero(np.isin(self.status.ravel(), codes))


def block_max(a: np.ndarray, max_side: int) -> tuple[np.ndarray, int]:
    """Shrink a 2-D code array so no side exceeds ``max_side``: each block keeps its maximum.

    Returns the array and the block size (1 when nothing was shrunk)."""
    k = max(1, -(-max(a.shape) // max_side))
    if k == 1:
        return a, 1
    n0, n1 = -(-a.shape[0] // k) * k, -(-a.shape[1] // k) * k
    padded = np.zeros((n0, n1), dtype=a.dtype)
    padded[: a.shape[0], : a.shape[1]] = a
    return padded.reshape(n0 // k, k, n1 // k, k).max(axis=(1, 3)), k


def coarse_edges(e: np.ndarray, k: int) -> np.ndarray:
    """Edges of the blocks of ``k`` cells that :func:`block_max` forms (the last may be short)."""
    out = e[::k]
    return out if out[-1] == e[-1] else np.append(out, e[-1])
