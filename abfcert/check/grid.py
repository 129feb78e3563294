"""The base grid over the domain and the exact floating-point tiling by cells and leaves.

Edges. Dimension i has float edges ``e_0 = lo < e_1 < … < e_n = hi``; cell k is
``[e_k, e_{k+1}]``, so neighbouring cells share an endpoint *exactly* and the cells tile the
domain with no gap in floating point. Leaves. A leaf ``[a, b]`` is split at a float ``m`` with
``a < m < b``; both halves store that same ``m``, so leaves tile their parent exactly.
Cells are numbered in C order (last dimension fastest).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abfcert.errors import InputError
from abfcert.interval.rounding import F64


@dataclass(frozen=True)
class Grid:
    edges: tuple[F64, ...]

    @staticmethod
    def build(lo: list[float], hi: list[float], cells: list[int]) -> Grid:
        edges = []
        for i, (a, b, n) in enumerate(zip(lo, hi, cells, strict=True)):
            e = np.linspace(a, b, n + 1)
            e[0], e[-1] = a, b
            if not (np.diff(e) > 0).all():
                raise InputError(
                    f"grid is too fine for float64 in dimension {i} (cells would be empty)",
                    field="grid.cells",
                )
            edges.append(e)
        return Grid(tuple(edges))

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(e) - 1 for e in self.edges)

    @property
    def n_cells(self) -> int:
        return int(np.prod(self.shape))

    @property
    def n_dims(self) -> int:
        return len(self.edges)

    def multi_index(self, flat: np.ndarray) -> tuple[np.ndarray, ...]:
        return np.unravel_index(flat, self.shape)

    def boxes(self, flat: np.ndarray) -> tuple[F64, F64]:
        """Lower and upper corners of the cells with the given flat indices, shape (N, d)."""
        idx = self.multi_index(flat)
        lo = np.stack([self.edges[i][k] for i, k in enumerate(idx)], axis=1)
        hi = np.stack([self.edges[i][k + 1] for i, k in enumerate(idx)], axis=1)
        return lo, hi

    def touches_boundary(self, flat: np.ndarray) -> np.ndarray:
        idx = self.multi_index(flat)
        out = np.zeros(flat.shape, dtype=bool)
        for k, n in zip(idx, self.shape, strict=True):
            out |= (k == 0) | (k == n - 1)
        return out

    def cells_meeting(self, box_lo: list[float], box_hi: list[float]) -> np.ndarray:
        """Flat indices of the cells whose closed boxes intersect the closed box."""
        ranges = []
        for e, a, b in zip(self.edges, box_lo, box_hi, strict=True):
            ks = np.nonzero((e[:-1] <= b) & (e[1:] >= a))[0]
            ranges.append(ks)
        mesh = np.meshgrid(*ranges, indexing="ij")
        return np.ravel_multi_index(tuple(m.ravel() for m in mesh), self.shape)

    def widths(self) -> F64:
        """Nominal cell widths per dimension (for orientation classes and reports)."""
        return np.array([(e[-1] - e[0]) / (len(e) - 1) for e in self.edges])


def split(lo: F64, hi: F64) -> tuple[F64, F64, np.ndarray]:
    """Split every box into its 2^d children at float midpoints shared by both halves.

    Returns children (lo, hi) of shape (N·2^d, d) (children of box i are rows
    ``i·2^d … (i+1)·2^d − 1``) and, per child, whether it is genuine. A dimension that cannot
    be split (its endpoints equal or adjacent floats) keeps the whole of it in the lower half
    and gives a degenerate copy as the upper half, which is not genuine: the genuine children
    tile the box exactly, a box flat in some dimension (a face) included."""
    n, d = lo.shape
    mid = 0.5 * lo + 0.5 * hi
    ok_dim = (lo < mid) & (mid < hi)
    mid = np.where(ok_dim, mid, hi)  # unsplittable dimensions: degenerate right half
    k = 1 << d
    bits = (np.arange(k)[:, None] >> np.arange(d)[None, :]) & 1  # (2^d, d), 1 = upper half
    c_lo = np.where(bits[None, :, :] == 1, mid[:, None, :], lo[:, None, :])
    c_hi = np.where(bits[None, :, :] == 1, hi[:, None, :], mid[:, None, :])
    copy = ((bits[None, :, :] == 1) & ~ok_dim[:, None, :]).any(axis=2)
    return c_lo.reshape(n * k, d), c_hi.reshape(n * k, d), ~copy.reshape(n * k)


def split_along(lo: F64, hi: F64, dim: int) -> tuple[F64, F64, np.ndarray]:
    """Split every box in two at the float midpoint of dimension ``dim`` (shared by both
    halves): children of box i are rows ``2i`` (lower half) and ``2i + 1`` (upper half), and
    per child whether it is genuine (an unsplittable dimension: the lower half is the whole
    box, the upper half a degenerate copy; see :func:`split`)."""
    mid = 0.5 * lo[:, dim] + 0.5 * hi[:, dim]
    ok = (lo[:, dim] < mid) & (mid < hi[:, dim])
    mid = np.where(ok, mid, hi[:, dim])
    c_lo = np.repeat(lo, 2, axis=0)
    c_hi = np.repeat(hi, 2, axis=0)
    c_hi[0::2, dim] = mid
    c_lo[1::2, dim] = mid
    real = np.ones(c_lo.shape[0], dtype=bool)
    real[1::2] = ok
    return c_lo, c_hi, real
