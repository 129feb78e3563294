"""Per-leaf geometry of the level set: the orientation class and the expected area.

Both read the midpoint of the gradient enclosure; neither enters a proof (the orientation
only groups cells for the per-class ε, the area only the ε_area estimate), so a non-finite
gradient falls back to a neutral value instead of failing."""

from __future__ import annotations

import numpy as np

from abfcert.interval.rounding import F64


def _finite_mid(g_lo: F64, g_hi: F64) -> F64:
    mid = 0.5 * g_lo + 0.5 * g_hi
    return np.where(np.isfinite(mid), mid, 0.0)


def orientation(g_lo: F64, g_hi: F64, widths: F64) -> np.ndarray:
    """The axis of the largest gradient component in cell units, ``argmax |∂B/∂x_i|·h_i``."""
    mid = _finite_mid(g_lo, g_hi)
    return np.argmax(np.abs(mid) * widths, axis=1).astype(np.int8)  # type: ignore[no-any-return]


def level_set_area(g_lo: F64, g_hi: F64, lo: F64, hi: F64, dom_w: F64) -> F64:
    """Expected area of a level set crossing each box, in domain-normalised coordinates:
    ``V / Σ|n_i| h_i`` for unit normal n (Cavalieri over the crossing offsets)."""
    g = _finite_mid(g_lo, g_hi)
    h = (hi - lo) / dom_w
    vol = np.prod(h, axis=1)
    fallback = vol / np.max(h, axis=1)
    area = _area(g * dom_w, h, vol, fallback)
    bad = ~np.isfinite(area)
    if bad.any():  # huge gradients overflow |g|²; the formula is scale-free in g
        gn = g[bad] * dom_w
        top = np.abs(gn).max(axis=1, keepdims=True)
        area[bad] = _area(gn / np.where(top > 0, top, 1.0), h[bad], vol[bad], fallback[bad])
    return np.where(np.isfinite(area), area, fallback)


def _area(gn: F64, h: F64, vol: F64, fallback: F64) -> F64:
    norm = np.sqrt((gn * gn).sum(axis=1))
    denom = (np.abs(gn) * h).sum(axis=1)
    return np.where(denom > 0, vol * norm / np.where(denom > 0, denom, 1.0), fallback)
