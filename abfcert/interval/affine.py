"""Sound bounds of affine maps ``x ↦ W* x + b`` over boxes, with two GEMMs and no rounding-mode
changes (midpoint–radius form with a-priori error bounds).

Let ``W′ = W/2`` (exact), ``xc₂ = fl(lo + hi)``, ``xr₂ = fl(hi − lo)``,
``s = fl(xr₂ + κ|xc₂|)``. Then, for every x in [lo, hi] and every matrix ``W*`` with
``|W* − W| ≤ ρ|W|`` (ρ = 0 for exactly known weights; ρ > 0 when ``W`` is itself a rounded
product of weights):

    fl(c − r) ≤ W* x + b ≤ fl(c + r),   c = fl(W′ xc₂ + b),   r = fl(Wa s + β),

with ``κ = γ_{n+6} + 2ρ``, ``Wa = ↑(|W′| (1 + 2(n+12)u)(1 + 2ρ))``, ``β = ↑(2κ|b| + FLOOR)``.

Why: the exact range is ``W m + b ± |W| r``. The midpoint error is at most
``γ_{n+1}(|W′||xc₂| + |b|) + u|W′||xc₂|`` (any summation order, FMA or not); the ρ term adds
``ρ|W′|(|xc₂| + xr₂)(1 + u)``; turning ``c ∓ r`` into floats costs ``u(|c| + r)``. κ and β
absorb the |xc₂| and |b| terms, the factor in Wa absorbs the ``(1 − u)³(1 − γ_n)`` losses of
computing ``s``, ``Wa s`` and ``+ β``; FLOOR absorbs underflow. So the hot path needs no
``nextafter``. Containment against mpmath is tested in ``tests/interval``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abfcert.interval.rounding import F64, FLOOR, U, down, gamma, up

SMALLEST_WEIGHT = 1e-90
"""Nonzero weights must be at least this large in magnitude, so that halving and products of up
to three weights stay in the normal range, where relative error bounds hold."""


@dataclass(frozen=True)
class AffineLayer:
    """Precomputed constants for sound bounds of ``x ↦ W* x + b``, ``W`` of shape (m, n)."""

    weight: F64
    bias: F64
    half_t: F64  # (W/2)ᵀ, shape (n, m), C-contiguous for x @ half_t
    abs_t: F64  # Waᵀ
    beta: F64
    kappa: float

    @property
    def n_in(self) -> int:
        return int(self.weight.shape[1])

    @property
    def n_out(self) -> int:
        return int(self.weight.shape[0])

    @staticmethod
    def build(weight: F64, bias: F64 | None = None, *, rel_uncertainty: float = 0.0) -> AffineLayer:
        w = np.ascontiguousarray(weight, dtype=np.float64)
        if w.ndim != 2:
            raise ValueError("weight must be a matrix")
        m, n = w.shape
        b = np.zeros(m) if bias is None else np.asarray(bias, dtype=np.float64).reshape(m)
        if not (np.isfinite(w).all() and np.isfinite(b).all()):
            raise ValueError("weights and biases must be finite")
        half = w * 0.5
        if not np.array_equal(half * 2.0, w):
            raise ValueError(
                f"weights below {SMALLEST_WEIGHT:g} in magnitude are not supported (subnormal)"
            )
        rho = float(rel_uncertainty)
        kappa = gamma(n + 6) + 2.0 * rho
        factor = (1.0 + 2.0 * (n + 12) * U) * (1.0 + 2.0 * rho)
        wa = up(np.abs(half) * factor)
        beta = up(2.0 * kappa * np.abs(b) + FLOOR)
        return AffineLayer(
            weight=w,
            bias=b,
            half_t=np.ascontiguousarray(half.T),
            abs_t=np.ascontiguousarray(wa.T),
            beta=beta,
            kappa=kappa,
        )


def affine_bounds(layer: AffineLayer, lo: F64, hi: F64) -> tuple[F64, F64]:
    """Bounds of ``W* x + b`` for x in the boxes ``[lo, hi]`` (rows: boxes, shape (N, n))."""
    # in place where it saves a pass over memory; every rounding is as the formulas state
    xc2 = lo + hi
    s = np.abs(xc2)
    s *= layer.kappa
    s += hi - lo
    c = xc2 @ layer.half_t
    c += layer.bias
    r = s @ layer.abs_t
    r += layer.beta
    out_lo = c - r
    out_hi = np.add(c, r, out=c)
    # A non-finite input or an overflow makes the bounds meaningless: report "unknown". (The
    # sum of a row is finite iff all its entries are, unless it overflows: then check fully.)
    if not np.isfinite(r.sum()) or not np.isfinite(out_hi.sum()):
        bad = ~(np.isfinite(out_lo) & np.isfinite(out_hi))
        out_lo = np.where(bad, -np.inf, out_lo)
        out_hi = np.where(bad, np.inf, out_hi)
    return out_lo, out_hi


def affine_point(layer: AffineLayer, x: F64) -> F64:
    """Plain float ``W x + b`` (for searches and simulation, never for proofs)."""
    return x @ layer.weight.T + layer.bias


def dot_lower(a_lo: F64, a_hi: F64, b_lo: F64, b_hi: F64) -> F64:
    """Rigorous lower bound of ``Σᵢ aᵢ bᵢ`` for ``aᵢ ∈ [a_lo, a_hi]``, ``bᵢ ∈ [b_lo, b_hi]``
    (last axis summed): the **sum of per-coordinate minima** of the four endpoint products.

    (Taking the minimum over "corner sums" instead would be wrong: the coordinates vary
    independently, so the minimum of the sum is the sum of the minima.) Each product is stepped
    down past its rounding; the float sum is then lowered by ``γ_n Σ|pᵢ| + FLOOR``."""
    p = np.minimum(np.minimum(a_lo * b_lo, a_lo * b_hi), np.minimum(a_hi * b_lo, a_hi * b_hi))
    p = down(p)
    n = p.shape[-1]
    s = p.sum(axis=-1)
    err = up(gamma(n + 1) * np.abs(p).sum(axis=-1) + FLOOR)
    out = down(s - err)
    return np.where(np.isnan(out), -np.inf, out)


def dot_upper(a_lo: F64, a_hi: F64, b_lo: F64, b_hi: F64) -> F64:
    """Rigorous upper bound of ``Σᵢ aᵢ bᵢ`` (sum of per-coordinate maxima)."""
    return -dot_lower(-a_hi, -a_lo, b_lo, b_hi)


def linear_lower(coef: F64, lo: F64, hi: F64) -> F64:
    """Rigorous lower bound of ``Σᵢ coefᵢ xᵢ`` over the boxes, for point coefficients laid out
    as (n, N, K) (input axis first, so every elementwise pass runs over long rows) and boxes
    (N, n); result (N, K). Same rounding argument as :func:`dot_lower`."""
    n = coef.shape[0]
    total = None
    mags = None
    for i in range(n):
        c = coef[i]
        p = down(np.minimum(c * lo[:, i : i + 1], c * hi[:, i : i + 1]))
        total = p if total is None else total + p
        mags = np.abs(p) if mags is None else mags + np.abs(p)
    assert total is not None and mags is not None
    out = down(total - up(gamma(n + 2) * mags + FLOOR))
    return np.where(np.isnan(out), -np.inf, out)
