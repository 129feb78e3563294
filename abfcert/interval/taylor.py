"""Tight sound bounds for one-hidden-layer scalar networks ``B(x) = W2 σ(W1 x + b1) + b2``.

For a box ``c ± r`` (``c`` a float inside it, ``r`` an upward-rounded half-width) write
``Δ_j = W1_j·(x − c)``, ``|Δ_j| ≤ ρ_j = Σ_k |W1_jk| r_k``.

**Gradient, first-order Taylor with second-order remainder.** ``∇B(x) = Σ_j M_j σ′(z_j(x))``
with ``M_ji = W2_j W1_ji``, and ``σ′(z_j(c) + Δ_j) = σ′(z_j(c)) + σ″(z_j(c)) Δ_j
+ ½ σ‴(ξ_j) Δ_j²``, so for every x in the box

    ∇B(x) ∈ ∇B(c) + H(c)(x − c) + Σ_j M_j · ½ [σ‴(Z_j)] [0, ρ_j²],

where ``H(c) = Σ_j σ″(z_j(c)) M_j W1_jᵀ`` is the Hessian at the centre and ``Z_j`` the
pre-activation range over the box. The linear term ranges over ``± |H(c)| r``.

**Value, mean-value form.** ``B(x) = B(c) + ∇B(ξ)·(x − c)`` for some ξ in the box, so
``B(x) ∈ B(c) ± Σ_k mag(G_k) r_k`` with ``G`` the gradient enclosure above.

Every quantity is an interval computed with the sound affine products of
:mod:`abfcert.interval.affine` (``M`` and ``P_(ik)j = W2_j W1_ji W1_jk`` are rounded products of
weights, hence ρ = 1.5u and 3u), so the result encloses the real network's range.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abfcert.interval.affine import AffineLayer, affine_bounds
from abfcert.interval.core import Interval
from abfcert.interval.mlp import Network
from abfcert.interval.rounding import F64, FLOOR, U, down, gamma, up


@dataclass(frozen=True)
class TaylorModel:
    """Constants for Taylor bounds of a one-hidden-layer scalar network."""

    net: Network
    hessian_layer: AffineLayer  # Pᵀ, shape (n², m)
    abs_w1_t: F64  # |W1|ᵀ, (n, m)
    n_in: int

    @staticmethod
    def build(net: Network) -> TaylorModel:
        if not net.one_hidden_scalar or net.grad_layer is None:
            raise ValueError("Taylor bounds need a one-hidden-layer network with a scalar output")
        act = net.layers[0].activation
        if act.d2 is None or act.d3 is None:
            raise ValueError(f"activation {act.name} has no second/third derivative")
        w1 = net.layers[0].weight
        w2 = net.layers[1].weight[0]
        n = w1.shape[1]
        with np.errstate(over="ignore"):
            p = (w2[:, None, None] * w1[:, :, None]) * w1[:, None, :]  # (m, n, n), 2 roundings
        if not np.isfinite(p).all():
            raise ValueError("the Hessian's weight products overflow float64")
        hess = AffineLayer.build(p.reshape(w1.shape[0], n * n).T, None, rel_uncertainty=3.0 * U)
        return TaylorModel(net, hess, np.ascontiguousarray(np.abs(w1).T), n)


def _centre_and_radius(lo: F64, hi: F64) -> tuple[F64, F64]:
    c = np.clip(0.5 * lo + 0.5 * hi, lo, hi)
    r = np.maximum(up(c - lo), up(hi - c))
    return c, r


def _upper_abs_matvec(x: F64, a_t: F64) -> F64:
    """Upper bound of ``x @ a_t`` for nonnegative ``x`` and ``a_t``."""
    n = a_t.shape[0]
    return up(x @ a_t * (1.0 + gamma(n + 2)) + FLOOR)


def gradient_bounds(model: TaylorModel, lo: F64, hi: F64) -> tuple[F64, F64]:
    """Taylor-1 bounds of ∇B over the boxes, shape (N, n)."""
    g_lo, g_hi, _ = _gradient_and_centre(model, lo, hi)
    return g_lo, g_hi


def _gradient_and_centre(
    model: TaylorModel, lo: F64, hi: F64
) -> tuple[F64, F64, tuple[F64, F64, F64]]:
    net = model.net
    l1 = net.layers[0]
    act = l1.activation
    assert act.d2 is not None and act.d3 is not None and net.grad_layer is not None
    c, r = _centre_and_radius(lo, hi)
    zc = Interval(*affine_bounds(l1.affine, c, c))
    z_box = Interval(*affine_bounds(l1.affine, lo, hi))
    # gradient and Hessian at the centre
    hc, d1c, d2c = act.centre(zc)
    gc_lo, gc_hi = affine_bounds(net.grad_layer, d1c.lo, d1c.hi)
    h_lo, h_hi = affine_bounds(model.hessian_layer, d2c.lo, d2c.hi)
    n = model.n_in
    h_mag = np.maximum(np.abs(h_lo), np.abs(h_hi)).reshape(-1, n, n)
    lin = up(np.einsum("nik,nk->ni", h_mag, r) * (1.0 + gamma(n + 2)) + FLOOR)
    # second-order remainder Σ_j M_j ½ σ‴(Z_j) [0, ρ_j²]
    rho = _upper_abs_matvec(r, model.abs_w1_t)
    half_rho2 = up(0.5 * up(rho * rho))
    _, _, d3 = act.box(z_box)
    t_lo = down(np.minimum(d3.lo, 0.0) * half_rho2)
    t_hi = up(np.maximum(d3.hi, 0.0) * half_rho2)
    rem_lo, rem_hi = affine_bounds(net.grad_layer, t_lo, t_hi)
    g_lo = down(down(gc_lo - lin) + rem_lo)
    g_hi = up(up(gc_hi + lin) + rem_hi)
    bad = ~(np.isfinite(g_lo) & np.isfinite(g_hi))
    g_lo = np.where(bad, -np.inf, g_lo)
    g_hi = np.where(bad, np.inf, g_hi)
    return g_lo, g_hi, (r, hc.lo, hc.hi)


def value_and_gradient_bounds(model: TaylorModel, lo: F64, hi: F64) -> tuple[F64, F64, F64, F64]:
    """Mean-value bounds of B (shape (N,)) and Taylor-1 bounds of ∇B (shape (N, n))."""
    g_lo, g_hi, (r, hc_lo, hc_hi) = _gradient_and_centre(model, lo, hi)
    bc_lo, bc_hi = affine_bounds(model.net.layers[1].affine, hc_lo, hc_hi)
    g_mag = np.maximum(np.abs(g_lo), np.abs(g_hi))
    spread = up((g_mag * r).sum(axis=1) * (1.0 + gamma(model.n_in + 2)) + FLOOR)
    v_lo = down(bc_lo[:, 0] - spread)
    v_hi = up(bc_hi[:, 0] + spread)
    v_lo = np.where(np.isnan(v_lo), -np.inf, v_lo)
    v_hi = np.where(np.isnan(v_hi), np.inf, v_hi)
    return v_lo, v_hi, g_lo, g_hi


_TANH_E = 2.0**-44 + 2.0**-52  # library tanh error bound (see activations._E)
_PAD_CENTRE = _TANH_E + 2.0**-50
_PAD_D1 = 2.01 * _TANH_E + 2.0**-51


def value_bounds_mean_value(model: TaylorModel, lo: F64, hi: F64) -> tuple[F64, F64]:
    """The cheap mean-value form ``B(c) ± Σ_k mag(G_k) r_k`` with the *IBP* gradient
    enclosure ``G = Σ_j M_j σ′(Z_j)`` over the box (no Hessian, no remainder), for tanh
    networks (other activations fall back to the Taylor form).

    With ``z(c) ∈ [zm ± hw]`` and ``z(x) − z(c) = W1 (x − c)``, ``|·| ≤ ρ = |W1| r``:
    ``tanh z(c) ∈ tanh(zm) ± (hw + E)`` (1-Lipschitz, library error E), and since tanh′ is
    even and decreasing in |z|, ``σ′(z(x)) ∈ [1 − tanh(a⁺)², 1 − tanh(a⁻)²]`` with
    ``a^± = |zm| ± (hw + ρ)`` rounded outward (a⁻ clamped at 0), padded for E and rounding."""
    net = model.net
    l1, l2 = net.layers
    assert net.grad_layer is not None
    if l1.activation.name != "tanh":
        v_lo, v_hi, _, _ = value_and_gradient_bounds(model, lo, hi)
        return v_lo, v_hi
    c, r = _centre_and_radius(lo, hi)
    zc_lo, zc_hi = affine_bounds(l1.affine, c, c)
    rho = _upper_abs_matvec(r, model.abs_w1_t)
    zm = 0.5 * zc_lo + 0.5 * zc_hi
    hw = np.maximum(zm - zc_lo, zc_hi - zm) * (1.0 + 2.0**-50)
    t = np.tanh(zm)
    pad = hw + _PAD_CENTRE
    h_lo = np.maximum(t - pad, -1.0)
    h_hi = np.minimum(t + pad, 1.0)
    bc_lo, bc_hi = affine_bounds(l2.affine, h_lo, h_hi)
    w = (hw + rho) * (1.0 + 2.0**-50)
    a = np.abs(zm)
    a_lo = np.maximum(down(a - w), 0.0)
    a_hi = up(a + w)
    t_far = np.tanh(a_hi)
    t_near = np.tanh(a_lo)
    d_lo = np.maximum(1.0 - t_far * t_far - _PAD_D1, 0.0)
    d_hi = np.minimum(1.0 - t_near * t_near + _PAD_D1, 1.0)
    g_lo, g_hi = affine_bounds(net.grad_layer, d_lo, d_hi)
    g_mag = np.maximum(np.abs(g_lo), np.abs(g_hi))
    spread = up((g_mag * r).sum(axis=1) * (1.0 + gamma(model.n_in + 2)) + FLOOR)
    v_lo = down(bc_lo[:, 0] - spread)
    v_hi = up(bc_hi[:, 0] + spread)
    return np.where(np.isnan(v_lo), -np.inf, v_lo), np.where(np.isnan(v_hi), np.inf, v_hi)
