"""A priori bounds of the error of evaluating an MLP in IEEE binary32, over boxes.

A controller that runs in float32 (torch on CPU, numpy float32) computes, from the float64
normalised input ``z`` (inside the checker's outward-rounded input box), ``h̃₀ = fl₃₂(z)``,
``ã_l = fl₃₂(W_l h̃_{l−1} + b_l)`` in any summation order, with or without FMA, and
``h̃_l = σ̃(ã_l)`` with a library activation. With ``u = 2⁻²⁴``, ``η = 2⁻¹⁴⁹`` (the smallest
subnormal) and ``γ_n = n u / (1 − n u)`` (Higham, Thm 3.5 with underflow):

    |h̃₀ − z| ≤ u|z| + η
    |ã_l − a_l| ≤ γ_{n+1}(|W| |h̃_{l−1}| + |b|) + (n + 1)η + |W| e_{l−1},   a_l = W h_{l−1} + b
    |h̃_l − h_l| ≤ Lip(σ)|ã_l − a_l| + ρ_σ |σ(ã_l)| + α_σ =: e_l

where ``h_l`` is the exact network at ``z``, ``|h̃_{l−1}| ≤ mag(H_{l−1}) + e_{l−1}`` with ``H`` the
exact network's IBP enclosure over the box, and ``(ρ_σ, α_σ)`` the activation library's
relative and absolute slack (relu and identity are exact in float; tanh, sigmoid and softplus
get ``ρ = 2⁻²⁰`` — 16 binary32 ulp, 16× the ≤ 1 ulp of glibc's and SLEEF's float32 tanh — and
``α = 2⁻¹⁴⁰``). The tanh squash and the rescale to [low, high] done in float32 (SB3's
``low + 0.5(t + 1)(high − low)``) add ``half·e_t + 4u(|low| + |high| + 2|high − low|) + 4η``.
Every bound below is computed in float64 and then multiplied by ``1 + 2⁻²⁰``, which dominates
the float64 rounding of these few-term non-negative sums (relative ≤ (n + 8)·2⁻⁵³)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abfcert.interval.mlp import Network, forward_bounds
from abfcert.interval.rounding import F64, down, up

U32 = 2.0**-24
ETA32 = 2.0**-149
LIBRARY_REL = 2.0**-20
LIBRARY_ABS = 2.0**-140
MARGIN = 1.0 + 2.0**-20
SAFE_MAGNITUDE = 2.0**126
"""Values below this cannot overflow binary32 in one more rounding (its largest is ≈ 2¹²⁸)."""

_LIPSCHITZ = {
    "relu": 1.0,
    "identity": 1.0,
    "abs": 1.0,
    "tanh": 1.0,
    "sigmoid": 0.25,
    "softplus": 1.0,
}
_EXACT = ("relu", "identity", "abs")


def gamma32(n: int) -> float:
    """``γ_n`` for binary32 (``n u < 1`` is required)."""
    if n * U32 >= 0.5:
        raise ValueError(f"float32 sums of {n} terms are too long for an a priori bound")
    return n * U32 / (1.0 - n * U32) * MARGIN


def representable(values: F64) -> bool:
    """Whether every value is exactly a binary32 number (finite)."""
    v = np.asarray(values, dtype=np.float64)
    with np.errstate(over="ignore"):
        f = v.astype(np.float32).astype(np.float64)
    return bool(np.array_equal(f, v) and np.isfinite(f).all())


@dataclass(frozen=True)
class Float32Network:
    """The constants of the error bound of one network (|W|ᵀ, |b|, γ per layer)."""

    net: Network
    abs_w_t: tuple[F64, ...]
    abs_b: tuple[F64, ...]
    gammas: tuple[float, ...]

    @staticmethod
    def build(net: Network) -> Float32Network:
        for layer in net.layers:
            if layer.activation.name not in _LIPSCHITZ:  # pragma: no cover - schema limits it
                raise ValueError(f"no float32 error model for {layer.activation.name}")
        return Float32Network(
            net,
            tuple(np.ascontiguousarray(np.abs(d.weight).T) for d in net.layers),
            tuple(np.abs(d.bias) for d in net.layers),
            tuple(gamma32(d.affine.n_in + 1) for d in net.layers),
        )


def _mag(lo: F64, hi: F64) -> F64:
    return np.maximum(np.abs(lo), np.abs(hi))


def _widened_forward(
    f32: Float32Network, lo: F64, hi: F64
) -> tuple[list[tuple[F64, F64]], list[F64], F64, F64]:
    """The a priori recurrence (module doc), layer by layer: the exact pre-activation
    enclosure widened by ``|ã_l − a_l|`` (so it holds every partially rounded evaluation too),
    the perturbation each layer adds at its pre-activation (its own rounding, and through
    ``|W_l|`` the rounding of its input: the float32 input, or the previous activation's
    library error), the plain bound ``e_L`` on ``|h̃_L − h_L|``, and the output activation's
    own library error."""
    layers = f32.net.layers
    fwd = forward_bounds(f32.net, lo, hi)
    safe = _mag(lo, hi) < SAFE_MAGNITUDE
    e = np.zeros_like(lo)  # |h̃_{l−1} − σ(ã_{l−1})| is in `extra`; e is the propagated part
    extra = np.where(safe, (U32 * _mag(lo, hi) + ETA32) * MARGIN, np.inf)
    prev_lo, prev_hi = lo, hi
    widened, added = [], []
    for k, layer in enumerate(layers):
        h_mag = _mag(prev_lo, prev_hi) + e + extra
        n = layer.affine.n_in + 1
        rounding = f32.gammas[k] * (h_mag @ f32.abs_w_t[k] + f32.abs_b[k]) + n * ETA32
        own = (rounding + extra @ f32.abs_w_t[k]) * MARGIN
        a_err = (e @ f32.abs_w_t[k] + own) * MARGIN
        z, h = fwd[k]
        a_err = np.where(_mag(z.lo, z.hi) + a_err < SAFE_MAGNITUDE, a_err, np.inf)
        widened.append((down(z.lo - a_err), up(z.hi + a_err)))
        added.append(own)
        name = layer.activation.name
        e = _LIPSCHITZ[name] * a_err
        extra = np.zeros_like(e)
        if name not in _EXACT:
            extra = (LIBRARY_REL * (_mag(h.lo, h.hi) + e) + LIBRARY_ABS) * MARGIN
        prev_lo, prev_hi = h.lo, h.hi
    return widened, added, np.asarray((e + extra) * MARGIN), extra


def _sensitivities(f32: Float32Network, widened: list[tuple[F64, F64]]) -> list[F64]:
    """Per layer l, an upper bound of |∂y/∂a_l| (out × n_l per box) over the widened boxes:
    reverse mode, ``∂y/∂a_L = σ_L′``, ``∂y/∂a_l = (∂y/∂a_{l+1} W_{l+1}) ⊙ σ_l′(A_l)``, each
    interval times point product as midpoint ± radius (+ its float64 rounding, γ_n|mid||W|)."""
    layers = f32.net.layers
    out = []
    d_lo, d_hi = _derivative(layers[-1].activation, widened[-1])
    g_mid = np.einsum("oj,nj->noj", np.eye(d_lo.shape[1]), 0.5 * (d_lo + d_hi))
    g_rad = np.einsum("oj,nj->noj", np.eye(d_lo.shape[1]), 0.5 * (d_hi - d_lo))
    out.append(np.abs(g_mid) + g_rad)
    for k in range(len(layers) - 2, -1, -1):
        w = layers[k + 1].weight
        n = w.shape[0]
        c = g_mid @ w
        r = (g_rad @ np.abs(w) + gamma_f64(n) * (np.abs(g_mid) @ np.abs(w))) * MARGIN
        d_lo, d_hi = _derivative(layers[k].activation, widened[k])
        # [c − r, c + r] · [d_lo, d_hi]: the product's range, as a midpoint and radius
        p = [
            (c - r) * d_lo[:, None, :],
            (c - r) * d_hi[:, None, :],
            (c + r) * d_lo[:, None, :],
            (c + r) * d_hi[:, None, :],
        ]
        p_lo, p_hi = np.minimum.reduce(p), np.maximum.reduce(p)
        g_mid, g_rad = 0.5 * (p_lo + p_hi), (0.5 * (p_hi - p_lo)) * MARGIN
        out.append(np.abs(g_mid) + g_rad)
    return out[::-1]


def gamma_f64(n: int) -> float:
    u = 2.0**-53
    return n * u / (1.0 - n * u) * MARGIN


def _derivative(act: object, box: tuple[F64, F64]) -> tuple[F64, F64]:
    from abfcert.interval.core import Interval

    d = act.d1(Interval(box[0], box[1]))  # type: ignore[attr-defined]
    return np.asarray(d.lo), np.asarray(d.hi)


def output_error(f32: Float32Network, lo: F64, hi: F64) -> F64:
    """Per box (rows of the normalised input box ``lo, hi``) and output, a bound on
    ``|ỹ − y|`` between the float32 evaluation and the exact network at the same input; inf
    where a float32 value might overflow (then nothing is bounded).

    Telescoping over the layers: introduce the roundings one layer at a time; the change due
    to layer l's rounding ``δ_l`` is ``N_{l→L}(ā + δ) − N_{l→L}(ā)`` with both pre-activations
    in the widened box ``A_l``, so it lies in ``J(A_l)·δ`` (the Clarke Jacobian of the rest
    of the network, enclosed over the widened boxes — relu′ is [0, 1] where the box meets the
    kink). So ``|ỹ − y| ≤ Σ_l |∂y/∂a_l| δ_l``, which keeps the cancellations of the weight
    products that the plain recurrence (``e_l = |W| e_{l−1} + δ_l``) loses; both are sound,
    and the smaller is returned."""
    widened, own, plain, last = _widened_forward(f32, lo, hi)
    if not np.isfinite(plain).all():
        return np.where(np.isfinite(plain), plain, np.inf)
    sens = _sensitivities(f32, widened)
    total = np.zeros_like(plain)
    for g, d in zip(sens, own, strict=True):
        total = total + np.einsum("noj,nj->no", g, d)
    total = (total + last) * MARGIN
    out = np.minimum(total, plain)
    return np.asarray(np.where(np.isfinite(out), out, np.inf))


def squash_error(e_y: F64, low: F64, high: F64) -> F64:
    """The error of ``low + 0.5(tanh(ỹ) + 1)(high − low)`` in float32 beyond the exact squash of
    the exact output, given ``|ỹ − y| ≤ e_y`` (tanh is 1-Lipschitz)."""
    half = 0.5 * (high - low)
    e_t = e_y + LIBRARY_REL + LIBRARY_ABS
    ops = 4.0 * U32 * (np.abs(low) + np.abs(high) + 2.0 * np.abs(high - low)) + 4.0 * ETA32
    return np.asarray((np.abs(half) * e_t + ops) * MARGIN)
