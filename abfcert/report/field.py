"""B on a plotting plane and its zero-level set, split by the certificate's cell decisions.

B is evaluated in plain float64 at grid points (a picture, never a bound). The zero-level
set is the piecewise-linear contour of those samples. Each contour segment is classed by the
certificate's codes at its two ends and its midpoint: **leaking** if any lies in an undecided
or violating cell, **certified** only if all three lie in certified cells, otherwise
**unresolved** (the plotted contour strays from the boundary cells by the plotting
resolution). So blue is drawn only where the certificate certified every cell touched.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import contourpy
import numpy as np

from abfcert.report.cellmap import CERTIFIED, LEAKING, CellMap

Evaluator = Callable[[np.ndarray], np.ndarray]
CLASSES = ("certified", "leaking", "unresolved")
_ROW_BUDGET = 1 << 22  # rows × widest layer per evaluation chunk (≈ 32 MB of float64)


def chunked(f: Evaluator, width: int) -> Evaluator:
    """``f`` applied in row chunks so that memory stays bounded for wide networks."""
    rows = max(256, _ROW_BUDGET // max(1, width))

    def run(x: np.ndarray) -> np.ndarray:
        if x.shape[0] == 0:
            return np.empty(0)
        return np.concatenate([f(x[a : a + rows]) for a in range(0, x.shape[0], rows)])

    return run


@dataclass(frozen=True)
class Plane:
    """A plotting plane: axes ``i`` (horizontal) and ``j`` (vertical), others fixed."""

    i: int
    j: int
    fixed: dict[int, float]

    def points(self, u: np.ndarray, v: np.ndarray, d: int) -> np.ndarray:
        """Full-dimensional points for plane coordinates ``u`` (axis i) and ``v`` (axis j)."""
        out = np.empty((u.size, d))
        for a in range(d):
            if a == self.i:
                out[:, a] = u
            elif a == self.j:
                out[:, a] = v
            else:
                out[:, a] = self.fixed[a]
        return out


@dataclass(frozen=True)
class Sampled:
    """B sampled on a plane: ``z[r, c]`` at ``(x[c], y[r])``."""

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray


def sample(b: Evaluator, cm: CellMap, plane: Plane, n: tuple[int, int]) -> Sampled:
    ei, ej = cm.edges[plane.i], cm.edges[plane.j]
    x = np.linspace(ei[0], ei[-1], n[0])
    y = np.linspace(ej[0], ej[-1], n[1])
    xx, yy = np.meshgrid(x, y)
    z = b(plane.points(xx.ravel(), yy.ravel(), len(cm.dims))).reshape(yy.shape)
    return Sampled(x, y, z)


def zero_lines(s: Sampled) -> list[np.ndarray]:
    """The zero-level polylines of the samples, each of shape (N, 2)."""
    z = np.where(np.isfinite(s.z), s.z, np.nan)
    gen = contourpy.contour_generator(s.x, s.y, z, line_type=contourpy.LineType.Separate)
    return [np.asarray(line) for line in gen.lines(0.0) if len(line) >= 2]


def _segment_classes(line: np.ndarray, cm: CellMap, plane: Plane) -> np.ndarray:
    d = len(cm.dims)
    mid = 0.5 * (line[:-1] + line[1:])
    codes = [cm.lookup(plane.points(p[:, 0], p[:, 1], d)) for p in (line[:-1], mid, line[1:])]
    stack = np.stack(codes)
    leak = np.isin(stack, LEAKING).any(axis=0)
    cert = (stack == CERTIFIED).all(axis=0)
    return np.where(leak, 1, np.where(cert, 0, 2))


def _runs(line: np.ndarray, cls: np.ndarray) -> list[tuple[int, np.ndarray]]:
    """Maximal runs of consecutive segments with the same class, as (class, vertices)."""
    out = []
    start = 0
    for k in range(1, cls.size + 1):
        if k == cls.size or cls[k] != cls[start]:
            out.append((int(cls[start]), line[start : k + 1]))
            start = k
    return out


def classified_zero_set(s: Sampled, cm: CellMap, plane: Plane) -> dict[str, list[np.ndarray]]:
    """Zero-level polylines grouped by class (see the module doc)."""
    groups: dict[str, list[np.ndarray]] = {c: [] for c in CLASSES}
    for line in zero_lines(s):
        for c, verts in _runs(line, _segment_classes(line, cm, plane)):
            groups[CLASSES[c]].append(verts)
    return groups


def nan_joined(lines: list[np.ndarray]) -> np.ndarray:
    """Polylines joined into one (N, 2) array with NaN rows between them (one plot call)."""
    if not lines:
        return np.empty((0, 2))
    parts: list[np.ndarray] = []
    for line in lines:
        parts += [line, np.full((1, 2), np.nan)]
    return np.concatenate(parts[:-1])
