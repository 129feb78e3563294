"""Multilayer perceptrons as numbers, and their sound interval (IBP) bounds.

``z_l = W_l h_{l−1} + b_l``, ``h_l = σ_l(z_l)``, ``h_0 = x``; the output is ``h_L``. The
network is exactly the serialized float64 weights, evaluated in real arithmetic: every bound
here encloses that real function.

* value bounds: affine layers by :func:`affine_bounds`, activations by their monotone pieces;
* Jacobian bounds (forward mode): ``J_{z_1} = W_1``, ``J_{h_l} = σ′(Z_l) ⊙ J_{z_l}``,
  ``J_{z_{l+1}} = W_{l+1} J_{h_l}`` (one sound matrix–interval product per input column). For
  one hidden layer and one output, ``∇B = Σ_j σ′(z_j) W2_j W1_j:`` is a single product of the
  interval vector ``σ′(Z)`` with the matrix ``M_ji = W2_j W1_ji`` (rounded: ρ = u).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from abfcert.interval.activations import Activation, get
from abfcert.interval.affine import AffineLayer, affine_bounds
from abfcert.interval.core import Interval, mul
from abfcert.interval.rounding import F64, U


@dataclass(frozen=True)
class Dense:
    """One layer: ``σ(W x + b)``."""

    affine: AffineLayer
    linear: AffineLayer  # the same W without bias (for Jacobian products)
    activation: Activation

    @property
    def weight(self) -> F64:
        return self.affine.weight

    @property
    def bias(self) -> F64:
        return self.affine.bias


@dataclass(frozen=True)
class Network:
    """A feed-forward network with precomputed constants for sound bounds."""

    layers: tuple[Dense, ...]
    grad_layer: AffineLayer | None = field(default=None)
    """For one hidden layer and one output: ``Mᵀ`` with ``M_ji = W2_j W1_ji`` (see module doc)."""

    @property
    def n_in(self) -> int:
        return self.layers[0].affine.n_in

    @property
    def n_out(self) -> int:
        return self.layers[-1].affine.n_out

    @property
    def one_hidden_scalar(self) -> bool:
        return (
            len(self.layers) == 2
            and self.n_out == 1
            and self.layers[1].activation.name == "identity"
        )


def build_network(layers: Sequence[tuple[F64, F64, str]]) -> Network:
    """A network from ``(W, b, activation)`` triples (W of shape (out, in))."""
    dense = []
    prev = None
    for i, (w, b, act) in enumerate(layers):
        w = np.asarray(w, dtype=np.float64)
        if prev is not None and w.shape[1] != prev:
            raise ValueError(f"layer {i} expects {w.shape[1]} inputs, previous layer gives {prev}")
        prev = w.shape[0]
        dense.append(Dense(AffineLayer.build(w, b), AffineLayer.build(w), get(act)))
    net = Network(tuple(dense))
    if net.one_hidden_scalar:
        w1, w2 = dense[0].weight, dense[1].weight[0]
        with np.errstate(over="ignore"):
            m = w2[:, None] * w1  # M_ji, rounded once: |M* − M| ≤ u|M*|
        if np.isfinite(m).all():  # else the general Jacobian product (it overflows soundly)
            net = Network(net.layers, AffineLayer.build(m.T, None, rel_uncertainty=1.5 * U))
    return net


def forward_point(net: Network, x: F64) -> F64:
    """Plain float evaluation, rows of ``x`` are inputs (never used for proofs)."""
    h = x
    for layer in net.layers:
        h = layer.activation.point(h @ layer.weight.T + layer.bias)
    return h


def gradient_point(net: Network, x: F64) -> F64:
    """Plain float Jacobian, shape (N, out, in) (for searches)."""
    h = x
    jac = np.broadcast_to(np.eye(net.n_in), (x.shape[0], net.n_in, net.n_in)).copy()
    for layer in net.layers:
        z = h @ layer.weight.T + layer.bias
        jz = np.einsum("oi,nik->nok", layer.weight, jac)
        if layer.activation.d1 is None:  # pragma: no cover - every activation has d1
            raise ValueError("activation without derivative")
        d = layer.activation.d1(Interval(z, z)).mid
        jac = d[:, :, None] * jz
        h = layer.activation.point(z)
    return jac


def forward_bounds(net: Network, lo: F64, hi: F64) -> list[tuple[Interval, Interval]]:
    """IBP bounds of every layer's pre-activation ``z_l`` and output ``h_l`` over the boxes."""
    out = []
    h = Interval(lo, hi)
    for layer in net.layers:
        z = Interval(*affine_bounds(layer.affine, h.lo, h.hi))
        h = layer.activation.value(z)
        out.append((z, h))
    return out


def preactivation_bounds(net: Network, lo: F64, hi: F64) -> list[tuple[F64, F64]]:
    """IBP bounds of every ``z_l`` over the boxes (the last entry is the output layer)."""
    return [(z.lo, z.hi) for z, _ in forward_bounds(net, lo, hi)]


def _d1(layer: Dense, z: Interval, h: Interval | None) -> Interval:
    act = layer.activation
    if h is not None and act.d1_from_value is not None:
        return act.d1_from_value(h)
    return act.d1(z)


def value_bounds(net: Network, lo: F64, hi: F64) -> tuple[F64, F64]:
    """IBP bounds of the network output over the boxes, shape (N, out)."""
    z_lo, z_hi = preactivation_bounds(net, lo, hi)[-1]
    h = net.layers[-1].activation.value(Interval(z_lo, z_hi))
    return h.lo, h.hi


def jacobian_bounds(net: Network, lo: F64, hi: F64) -> tuple[F64, F64]:
    """IBP bounds of the Jacobian ∂out/∂x over the boxes, shape (N, out, in)."""
    fwd = forward_bounds(net, lo, hi)
    return jacobian_from_preactivations(net, [(z.lo, z.hi) for z, _ in fwd], [h for _, h in fwd])


def value_and_jacobian_bounds(net: Network, lo: F64, hi: F64) -> tuple[F64, F64, F64, F64]:
    """IBP value (N, out) and Jacobian (N, out, in) bounds from one forward pass."""
    fwd = forward_bounds(net, lo, hi)
    pre = [(z.lo, z.hi) for z, _ in fwd]
    j_lo, j_hi = jacobian_from_preactivations(net, pre, [h for _, h in fwd])
    return fwd[-1][1].lo, fwd[-1][1].hi, j_lo, j_hi


def jacobian_from_preactivations(
    net: Network,
    pre: Sequence[tuple[F64, F64]],
    post: Sequence[Interval] | None = None,
) -> tuple[F64, F64]:
    n_rows = pre[0][0].shape[0]
    posts: Sequence[Interval | None] = post if post is not None else [None] * len(pre)
    if net.grad_layer is not None:
        d = _d1(net.layers[0], Interval(*pre[0]), posts[0])
        g_lo, g_hi = affine_bounds(net.grad_layer, d.lo, d.hi)
        return g_lo[:, None, :], g_hi[:, None, :]
    # general forward mode; J_{z_1} = W_1 exactly
    w1 = net.layers[0].weight
    j = Interval.of(np.broadcast_to(w1, (n_rows, *w1.shape)))
    for li, layer in enumerate(net.layers):
        if li > 0:
            j = _linear_times_interval_matrix(layer.linear, j)
        d = _d1(layer, Interval(*pre[li]), posts[li])
        j = mul(Interval(d.lo[:, :, None], d.hi[:, :, None]), j)
    return j.lo, j.hi


def _linear_times_interval_matrix(linear: AffineLayer, j: Interval) -> Interval:
    """``W · J`` for an interval matrix J of shape (N, m, n): one sound product per column."""
    n_rows, m, n = j.shape
    cols_lo = np.moveaxis(j.lo, 2, 1).reshape(n_rows * n, m)
    cols_hi = np.moveaxis(j.hi, 2, 1).reshape(n_rows * n, m)
    r_lo, r_hi = affine_bounds(linear, cols_lo, cols_hi)
    k = linear.n_out
    return Interval(
        np.moveaxis(r_lo.reshape(n_rows, n, k), 1, 2), np.moveaxis(r_hi.reshape(n_rows, n, k), 1, 2)
    )
