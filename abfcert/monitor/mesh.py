"""The monitor's grid: the certificate's grid with every cell split into r_1 × … × r_d sub-cells.

Why. Backward propagation over cells forgets where in a cell a state is: once an enclosure
touches a cell, the whole cell counts as reached. Where the state moves much less than a cell
per period (the speed changes by at most a·Δt = 0.03 m/s per 0.01 s against 0.36 m/s cells on
the kinematic grid), that rounding — not the dynamics — sets how fast danger spreads: one cell
per period in every direction where an enclosure pokes out of its cell. Sub-cells of the size
of a period's motion make the propagation follow the dynamics.

Exactness. Along dimension i the coarse edges ``e_0 < … < e_n`` get ``r_i − 1`` extra edges
``e_k + (e_{k+1} − e_k)·j/r_i`` inside each cell (floats; strictly increasing, checked). The
coarse edges are among the fine ones, so the sub-cells tile every coarse cell exactly and each
sub-cell lies in exactly one coarse cell, whose certificate decision it inherits.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from abfcert.check.grid import Grid
from abfcert.errors import InputError
from abfcert.interval.rounding import F64


def fine_edges(edges: F64, r: int) -> F64:
    """The edges of ``edges``'s cells each split into ``r`` equal parts (see the module doc)."""
    if r < 1:
        raise ValueError("refinement factors must be positive")
    if r == 1:
        return np.array(edges, dtype=np.float64)
    e = np.asarray(edges, dtype=np.float64)
    frac = np.arange(r, dtype=np.float64) / r
    inner = e[:-1, None] + (e[1:] - e[:-1])[:, None] * frac[None, :]
    out = np.concatenate([inner.ravel(), e[-1:]])
    if not (np.diff(out) > 0).all():
        raise InputError("the monitor's grid refinement is too fine for float64")
    return out


@dataclass(frozen=True)
class Mesh:
    """The certificate's grid ``coarse``, its refinement ``factors`` and the fine grid."""

    coarse: Grid
    factors: tuple[int, ...]
    fine: Grid

    @staticmethod
    def build(coarse: Grid, factors: tuple[int, ...] | list[int]) -> Mesh:
        fs = tuple(int(f) for f in factors)
        if len(fs) != coarse.n_dims or min(fs) < 1:
            raise InputError(f"the grid refinement needs {coarse.n_dims} positive factors")
        fine = Grid(tuple(fine_edges(e, f) for e, f in zip(coarse.edges, fs, strict=True)))
        return Mesh(coarse, fs, fine)

    def upsample(self, coarse_values: np.ndarray) -> np.ndarray:
        """Per fine cell (flat, C order) the value of its coarse cell."""
        a = np.asarray(coarse_values).reshape(self.coarse.shape)
        for axis, f in enumerate(self.factors):
            if f > 1:
                a = np.repeat(a, f, axis=axis)
        return a.ravel()

    def children(self, coarse_flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The fine cells of each coarse cell: (fine flat indices, index of the coarse cell in
        ``coarse_flat``), each coarse cell's children contiguous."""
        ks = self.coarse.multi_index(np.asarray(coarse_flat, dtype=np.int64))
        d = self.coarse.n_dims
        offsets = np.stack(
            np.meshgrid(*[np.arange(f) for f in self.factors], indexing="ij"), axis=-1
        ).reshape(-1, d)
        m = offsets.shape[0]
        fine_idx = [
            (ks[a][:, None] * self.factors[a] + offsets[None, :, a]).ravel() for a in range(d)
        ]
        flat = np.ravel_multi_index(tuple(fine_idx), self.fine.shape)
        parent = np.repeat(np.arange(len(ks[0])), m)
        return np.asarray(flat, dtype=np.int64), parent


def edges_digest(grid: Grid) -> str:
    """SHA-256 of a grid's float64 edges (little-endian), dimension by dimension, each
    preceded by its edge count."""
    h = hashlib.sha256()
    for e in grid.edges:
        h.update(len(e).to_bytes(8, "little"))
        h.update(np.ascontiguousarray(e, dtype="<f8").tobytes())
    return h.hexdigest()
