"""Sound CROWN bounds for ReLU (and linear) networks, in round-to-nearest float64.

CROWN (Zhang et al. 2018) propagates, backwards from a target ``t_k = Σ_j A_kj z_j + c_k``,
linear relaxations of every ReLU: ``h ≥ α z`` (α ∈ {0, 1}, for nonnegative coefficients) and
``h ≤ s (z − l)`` with ``s = u/(u − l)`` (unstable neurons, for negative coefficients), until the
target is a linear function of the input, which is then minimised over the box.

Floating point. The relaxations are exact inequalities between reals once ``s`` is a float
rounded *up* (``s ≥ u/(u − l)`` keeps the upper line above the ReLU at both ends of [l, u]). Every
coefficient product ``A′ = fl(A ⊙ D)``, ``A″ = fl(A′ W)`` and every constant ``fl(A′·b)`` is
inexact; instead of rounding them directionally we keep the float coefficients and subtract, per
target, an upper bound of the neglected terms: for a step through layer j,

    Σ_j |A′_kj| · v_j · γ_{w+4},   v_j = 2·mag(z_j) + (|W_j| mag(h_{j−1}))_j + |b_j|,

(the relaxation product, the intercept ``−s l`` and the matrix products, by Higham's a-priori
bound for any summation order, with ``mag`` the largest magnitude from the sound interval
bounds). Because ``α, s ∈ [0, 1]``, the first step from a fixed matrix A folds the slopes into
the first layer and its error bound is the constant matrix ``γ (|A||W_1|)``. The final linear
function is minimised over the box by the interval dot product (sum of per-coordinate minima).
Intermediate bounds are intersected with the IBP bounds (both are sound).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abfcert.interval.affine import affine_bounds, linear_lower
from abfcert.interval.core import Interval
from abfcert.interval.mlp import Network
from abfcert.interval.rounding import F64, FLOOR, down, gamma, up

CROWN_HIDDEN = ("relu", "identity")


@dataclass(frozen=True)
class _Folded:
    """Constants of the folded first step for a fixed target matrix A (K, w1)."""

    stacked_t: F64  # [A⁺ᵀ; A⁻ᵀ], (2 w1, K)
    err_x_t: F64  # ↑γ(|W1|ᵀ|A|ᵀ), (n, K)
    err_b_t: F64  # ↑γ|A|ᵀ, (w1, K)
    gamma: float


@dataclass(frozen=True)
class CrownModel:
    """Precomputed constants for CROWN on a network whose hidden layers are relu/identity."""

    net: Network
    abs_w: tuple[F64, ...]  # |W_l|ᵀ, for magnitude propagation
    folded: _Folded | None  # for the targets ±z_2 (networks with ≥ 1 hidden layer)

    @staticmethod
    def build(net: Network) -> CrownModel:
        for i, layer in enumerate(net.layers[:-1]):
            if layer.activation.name not in CROWN_HIDDEN:
                raise ValueError(
                    f"CROWN supports relu/identity hidden layers (layer {i} is "
                    f"{layer.activation.name})"
                )
        abs_w = tuple(np.ascontiguousarray(np.abs(d.weight).T) for d in net.layers)
        folded = None
        if len(net.layers) >= 2:
            w2 = net.layers[1].weight
            folded = _fold(np.concatenate([w2, -w2]), abs_w[0])
        return CrownModel(net, abs_w, folded)


def _fold(a: F64, abs_w1_t: F64) -> _Folded:
    stacked_t = np.ascontiguousarray(np.concatenate([np.maximum(a, 0.0).T, np.minimum(a, 0.0).T]))
    abs_a_t = np.abs(a).T
    g = gamma(2 * a.shape[1] + 8)
    err_x_t = np.ascontiguousarray(up((abs_w1_t @ abs_a_t) * (1 + g) * g))
    err_b_t = np.ascontiguousarray(up(abs_a_t * g * (1 + g)))
    return _Folded(stacked_t, err_x_t, err_b_t, g)


def _up_matvec(x: F64, a_t: F64) -> F64:
    """Upper bound of ``x @ a_t`` for nonnegative operands."""
    return up((x @ a_t) * (1.0 + gamma(a_t.shape[0] + 2)) + FLOOR)


@dataclass
class _Bounds:
    z_lo: F64
    z_hi: F64

    @property
    def mag(self) -> F64:
        return np.maximum(np.abs(self.z_lo), np.abs(self.z_hi))


def _relaxation(b: _Bounds, relu: bool) -> tuple[F64, F64, F64]:
    """(α, s, τ): lower slope for nonneg coefficients, upper slope and intercept τ = −s·l."""
    if not relu:
        one = np.ones_like(b.z_lo)
        return one, one, np.zeros_like(b.z_lo)
    l, u = b.z_lo, b.z_hi
    active = l >= 0.0
    unstable = (l < 0.0) & (u > 0.0)
    alpha = np.where(active | (unstable & (u > -l)), 1.0, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        s_un = np.minimum(up(u / down(u - l)), 1.0)
    # s ≥ u/(u − l) in reals; min with 1 is still ≥ since u/(u − l) < 1 for l < 0
    s = np.where(active, 1.0, np.where(unstable, s_un, 0.0))
    tau = np.where(unstable, -s * l, 0.0)
    return alpha, s, tau


def _h_mag(net: Network, bounds: list[_Bounds], j: int, x_mag: F64) -> F64:
    """Largest |h_j| (j = 0: the input)."""
    if j == 0:
        return x_mag
    b = bounds[j - 1]
    if net.layers[j - 1].activation.name == "relu":
        return np.maximum(b.z_hi, 0.0)
    return b.mag


def _folded_first_layer(
    model: CrownModel,
    a: F64 | None,
    c: F64,
    bounds1: _Bounds,
    lo: F64,
    hi: F64,
) -> F64:
    """Lower bounds of ``t = A h_1 + c`` (A fixed, shape (K, w1); ``None`` means the
    precomputed ``[W_2; −W_2]``) over the input boxes, where ``h_1 = σ(W_1 x + b_1)``;
    shape (N, K)."""
    layer1 = model.net.layers[0]
    w1, b1 = layer1.weight, layer1.bias
    relu = layer1.activation.name == "relu"
    alpha, s, tau = _relaxation(bounds1, relu)
    fold = model.folded if a is None else _fold(a, model.abs_w[0])
    assert fold is not None
    n_rows, n_in = lo.shape
    w1_rows = w1.shape[0]
    # Λ[:, :, i] = (α ⊙ W1[:, i]) A⁺ᵀ + (s ⊙ W1[:, i]) A⁻ᵀ, and the constant term, in one GEMM
    left = np.empty((n_in + 1, n_rows, 2 * w1_rows))
    left[:n_in, :, :w1_rows] = alpha[None, :, :] * w1.T[:, None, :]
    left[:n_in, :, w1_rows:] = s[None, :, :] * w1.T[:, None, :]
    left[n_in, :, :w1_rows] = alpha * b1
    left[n_in, :, w1_rows:] = s * b1 + tau
    prod = left.reshape((n_in + 1) * n_rows, 2 * w1_rows) @ fold.stacked_t
    prod = prod.reshape(n_in + 1, n_rows, -1)
    const = prod[n_in] + c
    x_mag = np.maximum(np.abs(lo), np.abs(hi))
    err = _up_matvec(x_mag, fold.err_x_t)
    err += _up_matvec(np.abs(b1) + np.abs(tau) + FLOOR, fold.err_b_t)
    err += up(np.abs(c) * fold.gamma + FLOOR)
    lin = linear_lower(prod[:n_in], lo, hi)
    return _finite_lower(down(down(lin + const) - up(err)))


def _finite_lower(x: F64) -> F64:
    return np.where(np.isnan(x), -np.inf, x)


def _backward_terms(
    model: CrownModel,
    target: int,
    a: F64,
    c: F64,
    bounds: list[_Bounds],
    lo: F64,
    hi: F64,
) -> tuple[F64, F64, F64]:
    """CROWN's linear lower bound of ``A h_{target−1} + c`` (target ≥ 2) over each box, as
    float coefficients ``coef`` (N, K, n), constants ``const`` (N, K) and ``err`` (N, K): for
    every x in the box, ``coef·x + const − err ≤ A h_{target−1}(x) + c`` in real arithmetic."""
    net = model.net
    x_mag = np.maximum(np.abs(lo), np.abs(hi))
    n_rows = lo.shape[0]
    coef = np.broadcast_to(a, (n_rows, *a.shape))
    const = np.broadcast_to(c, (n_rows, a.shape[0])).copy()
    err = np.zeros_like(const)
    for j in range(target - 1, 0, -1):  # h_j = σ(z_j), z_j = W_j h_{j−1} + b_j
        b = bounds[j - 1]
        layer = net.layers[j - 1]
        alpha, s, tau = _relaxation(b, layer.activation.name == "relu")
        pos = coef >= 0.0
        coef_relaxed = coef * np.where(pos, alpha[:, None, :], s[:, None, :])
        const += np.einsum("nkj,nj->nk", np.where(pos, 0.0, coef), tau)  # intercepts A⁻·(−s l)
        # through the affine layer j
        const += coef_relaxed @ layer.bias
        v = up(
            2.0 * b.mag
            + _up_matvec(_h_mag(net, bounds, j - 1, x_mag), model.abs_w[j - 1])
            + np.abs(layer.bias)
            + FLOOR
        )
        w = coef_relaxed.shape[2]
        err += up(
            np.einsum("nkj,nj->nk", np.abs(coef_relaxed), v) * gamma(w + 6) * (1 + gamma(w + 6))
        )
        coef = coef_relaxed @ layer.weight
    err += up(np.abs(const) * gamma(2 * target + 4) + FLOOR)  # the additions into const
    return coef, const, err


def _backward(
    model: CrownModel,
    target: int,
    a: F64,
    c: F64,
    bounds: list[_Bounds],
    lo: F64,
    hi: F64,
) -> F64:
    """Lower bounds of ``A h_{target−1} + c`` over the boxes by CROWN (generic, per-cell A)."""
    if target == 1:  # affine in the input
        lam = np.broadcast_to(a.T[:, None, :], (a.shape[1], lo.shape[0], a.shape[0]))
        err = up(gamma(a.shape[1] + 2) * np.abs(c) + FLOOR)
        return _finite_lower(down(down(linear_lower(lam, lo, hi) + c) - err))
    if target == 2:
        return _folded_first_layer(model, a, c, bounds[0], lo, hi)
    return _minimised(_backward_terms(model, target, a, c, bounds, lo, hi), lo, hi)


def _minimised(terms: tuple[F64, F64, F64], lo: F64, hi: F64) -> F64:
    """The lower bound over each box of the linear bound ``coef·x + const − err``."""
    coef, const, err = terms
    lin = linear_lower(np.moveaxis(coef, 2, 0), lo, hi)
    return _finite_lower(down(down(lin + const) - up(err)))


def _targets(layer_index: int, model: CrownModel) -> tuple[F64, F64]:
    """``A = [W; −W]`` and ``c = [b; −b]`` of a layer: the lower bounds of ±z."""
    layer = model.net.layers[layer_index]
    w, bias = layer.weight, layer.bias
    return np.concatenate([w, -w]), np.concatenate([bias, -bias])


def _layer_bounds(
    model: CrownModel, bounds: list[_Bounds], t: int, low: F64 | None, lo: F64, hi: F64
) -> _Bounds:
    """Layer t's pre-activation bounds: IBP from the layer below, intersected with the CROWN
    lower bounds ``low`` of ±z_t (t ≥ 2)."""
    layer = model.net.layers[t - 1]
    if t == 1:
        h_lo, h_hi = lo, hi
    else:
        below = bounds[t - 2]
        h = model.net.layers[t - 2].activation.value(Interval(below.z_lo, below.z_hi))
        h_lo, h_hi = h.lo, h.hi
    z_lo, z_hi = affine_bounds(layer.affine, h_lo, h_hi)  # IBP
    if low is not None:
        k = layer.weight.shape[0]
        z_lo = np.maximum(z_lo, low[:, :k])
        z_hi = np.minimum(z_hi, -low[:, k:])
    return _Bounds(z_lo, z_hi)


def _hidden_bounds(model: CrownModel, lo: F64, hi: F64, layers: int) -> list[_Bounds]:
    """Pre-activation bounds of the first ``layers`` layers over the boxes (CROWN ∩ IBP)."""
    bounds: list[_Bounds] = []
    for t in range(1, layers + 1):
        low = None
        if t == 2:  # the precomputed folded constants for ±z_2
            low = _folded_first_layer(model, None, _targets(1, model)[1], bounds[0], lo, hi)
        elif t >= 3:
            low = _backward(model, t, *_targets(t - 1, model), bounds, lo, hi)
        bounds.append(_layer_bounds(model, bounds, t, low, lo, hi))
    return bounds


def output_bounds(model: CrownModel, lo: F64, hi: F64) -> tuple[F64, F64]:
    """CROWN bounds of the network output over the boxes (N, out), intersected with IBP."""
    last = _hidden_bounds(model, lo, hi, len(model.net.layers))[-1]
    h = model.net.layers[-1].activation.value(Interval(last.z_lo, last.z_hi))
    return h.lo, h.hi


@dataclass(frozen=True)
class LinearBounds:
    """Linear bounds of the last layer's pre-activation ``z`` that hold over whole boxes:
    for every x in the box of row i, ``lower·x + lower_const ≤ z(x) ≤ upper·x + upper_const``
    in real arithmetic (float coefficients; the rounding of the CROWN products is already
    taken off the constants, rounded outward). Evaluated over any sub-box by
    :func:`linear_bounds_over`, they bound z there, usually much tighter than the box's own
    interval bounds — without another CROWN pass. ``z_lo, z_hi`` are the box's bounds."""

    lower: F64  # (N, out, n)
    lower_const: F64  # (N, out)
    upper: F64
    upper_const: F64
    z_lo: F64
    z_hi: F64


def output_linear_bounds(model: CrownModel, lo: F64, hi: F64) -> LinearBounds:
    """CROWN's linear bounds of the last pre-activation over each box (see :class:`LinearBounds`)."""
    n_layers = len(model.net.layers)
    a, c = _targets(n_layers - 1, model)
    k = a.shape[0] // 2
    if n_layers >= 3:  # the last layer's CROWN pass gives its bounds and the linear bounds
        bounds = _hidden_bounds(model, lo, hi, n_layers - 1)
        coef, const, err = _backward_terms(model, n_layers, a, c, bounds, lo, hi)
        low = _minimised((coef, const, err), lo, hi)
        bounds.append(_layer_bounds(model, bounds, n_layers, low, lo, hi))
    else:
        bounds = _hidden_bounds(model, lo, hi, n_layers)
    if n_layers == 1:
        coef = np.broadcast_to(a, (lo.shape[0], *a.shape))
        const = np.broadcast_to(c, (lo.shape[0], a.shape[0]))
        err = np.broadcast_to(up(gamma(a.shape[1] + 2) * np.abs(c) + FLOOR), const.shape)
    elif n_layers == 2:  # the bounds came from the folded step; the coefficients from this
        coef, const, err = _backward_terms(model, n_layers, a, c, bounds, lo, hi)
    shifted = down(const - up(err))  # ≤ const − err
    return LinearBounds(
        lower=np.ascontiguousarray(coef[:, :k, :]),
        lower_const=shifted[:, :k],
        upper=np.ascontiguousarray(-coef[:, k:, :]),
        upper_const=-shifted[:, k:],
        z_lo=bounds[-1].z_lo,
        z_hi=bounds[-1].z_hi,
    )


def linear_bounds_over(lb: LinearBounds, rows: np.ndarray, lo: F64, hi: F64) -> tuple[F64, F64]:
    """Bounds of z over the sub-boxes ``[lo, hi]`` of the boxes ``rows`` (each sub-box inside
    its box): the linear bounds minimised and maximised over the sub-box (sum of per-coordinate
    extrema, outward-rounded), intersected with the box's own bounds."""
    low = down(linear_lower(np.moveaxis(lb.lower[rows], 2, 0), lo, hi) + lb.lower_const[rows])
    neg_high = linear_lower(np.moveaxis(-lb.upper[rows], 2, 0), lo, hi) - lb.upper_const[rows]
    high = up(-down(neg_high))
    low = np.where(np.isnan(low), -np.inf, low)
    high = np.where(np.isnan(high), np.inf, high)
    return np.maximum(low, lb.z_lo[rows]), np.minimum(high, lb.z_hi[rows])
