"""Choosing the monitor grid's refinement factors (:mod:`abfcert.monitor.mesh`) from the
enclosures themselves.

On a deterministic sample of the cells that are not dangerous (evenly spaced in cell order),
the one-period endpoint enclosure *pokes* out of its cell by ``g_i = median(max(0, lo_i −
end_lo_i) + max(0, end_hi_i − hi_i))`` along dimension i. A poke much smaller than the cell
is what makes propagation over cells spread danger a whole cell per period; a dimension whose
median cell does not poke out at all needs no sub-cells. Starting from factors 1, the poking
dimension with the largest ``cell width / (r_i · g_i)`` is doubled while that ratio is at
least ``1/2`` — so a sub-cell ends up between a quarter and a half of a period's poke, and
propagation, which advances a whole number of sub-cells per period, overstates the motion by
at most about half — the factor stays ≤ ``MAX_FACTOR``, and the number of sub-cells to bound
stays within ``budget``. Any factors are
sound; these only decide how tight and how costly the levels are.
"""

from __future__ import annotations

import numpy as np

from abfcert.check.bounds import variable_boxes
from abfcert.check.problem import Problem
from abfcert.interval.rounding import F64
from abfcert.monitor.enclosure import one_step

SAMPLE = 1000
MAX_FACTOR = 64
MIN_RATIO = 0.5


def poke(p: Problem, lo: F64, hi: F64, u: tuple[F64, F64], dt: float, substeps: int) -> F64 | None:
    """Median one-period poke of the endpoint enclosure out of its box per dimension over a
    sample of the boxes, ``None`` when no enclosure in the sample was proved."""
    n = lo.shape[0]
    pick = np.unique(np.linspace(0, n - 1, min(SAMPLE, n)).astype(np.int64))
    a, b = lo[pick], hi[pick]
    v_lo, v_hi = variable_boxes(p, a, b)
    st = one_step(p, v_lo, v_hi, a, b, u[0][pick], u[1][pick], dt, substeps)
    if not st.ok.any():
        return None
    out = np.maximum(a - st.end_lo, 0.0) + np.maximum(st.end_hi - b, 0.0)
    return np.asarray(np.median(out[st.ok], axis=0), dtype=np.float64)


def auto_factors(
    p: Problem,
    lo: F64,
    hi: F64,
    u: tuple[F64, F64],
    dt: float,
    substeps: int,
    budget: int,
) -> tuple[int, ...]:
    """Refinement factors for the monitor's grid (see the module doc); ``lo, hi`` are the
    cells that are not dangerous, ``u`` their control bounds."""
    n, d = lo.shape
    r = np.ones(d, dtype=np.int64)
    if n == 0:
        return tuple(int(x) for x in r)
    g = poke(p, lo, hi, u, dt, substeps)
    if g is None:
        return tuple(int(x) for x in r)
    width = np.median(hi - lo, axis=0)
    moving = g > 0
    g = np.where(moving, g, 1.0)
    while n * int(np.prod(r)) * 2 <= budget:
        ratio = width / (r * g)
        ratio[~moving | (ratio < MIN_RATIO) | (r * 2 > MAX_FACTOR)] = -np.inf
        i = int(np.argmax(ratio))
        if not np.isfinite(ratio[i]):
            break
        r[i] *= 2
    return tuple(int(x) for x in r)
