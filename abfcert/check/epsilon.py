"""ε, the leaking share of the barrier's boundary.

``ε_cells = U / (U + Z)`` with U the uncertified base cells and Z the certified base cells that
provably contain a zero of B. Counting certified cells only when they provably meet the
boundary means looser bounds can never lower ε. Because cell counts weight the surface by the
grid's aspect, ε is also computed per orientation class (boundary cells grouped by the axis of
the largest component of ∇B in cell units, |∂B/∂x_i|·h_i); the verdict uses the largest class
value. ``ε_area`` weighs each leaf by the expected area of a level set crossing it
(domain-normalised coordinates) and is always labelled an estimate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abfcert.check.cells import CERTIFIED, UNDECIDED, VIOLATION
from abfcert.interval.rounding import F64

AREA_NOTE = (
    "estimate: each leaf weighs V/Σ|n_i|h_i (the mean area of a level set with the leaf's "
    "normal crossing it), in coordinates where the domain is the unit cube"
)


@dataclass(frozen=True)
class ClassValue:
    axis: int
    uncertified: int
    denominator: int
    epsilon: float | None


@dataclass(frozen=True)
class EpsilonResult:
    cells: float | None
    numerator: int
    denominator: int
    per_class: list[ClassValue]
    verdict_value: float | None
    area: float | None


def _ratio(num: int, den: int) -> float | None:
    return num / den if den else None


def compute_epsilon(
    status: np.ndarray,
    zero: np.ndarray,
    orient: np.ndarray,
    area_total: F64,
    area_leak: F64,
    n_dims: int,
) -> EpsilonResult:
    """``status``, ``zero``, ``orient`` and the areas are aligned over the boundary cells."""
    unc = (status == UNDECIDED) | (status == VIOLATION)
    cz = (status == CERTIFIED) & zero
    num, den = int(unc.sum()), int(unc.sum() + cz.sum())
    per = []
    for axis in range(n_dims):
        m = orient == axis
        u, z = int((unc & m).sum()), int((cz & m).sum())
        per.append(ClassValue(axis, u, u + z, _ratio(u, u + z)))
    vals = [c.epsilon for c in per if c.epsilon is not None]
    verdict_value = max(vals) if vals else _ratio(num, den)
    counted = unc | cz
    a_tot = float(area_total[counted].sum())
    a_leak = float(area_leak[unc].sum())
    area = a_leak / a_tot if a_tot > 0 else None
    return EpsilonResult(_ratio(num, den), num, den, per, verdict_value, area)
