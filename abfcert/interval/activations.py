"""Activation functions and the ranges of their first three derivatives over intervals.

Barrier networks must be C¹ (tanh, softplus, sigmoid, identity, square); controllers may also
use relu and abs. For the Jacobian and Taylor bounds we need σ′, σ″ and σ‴ over an interval;
each is written as a function of a monotone quantity whose range is known exactly:

* tanh, with t = tanh z:      σ′ = 1 − t²,   σ″ = −2t(1 − t²),   σ‴ = −2 + 8t² − 6t⁴
  (σ′ and σ‴ are functions of q = t² ∈ [0, 1]; σ‴ has its maximum 2/3 at q = 2/3.)
* sigmoid, with s = σ(z), p = s(1 − s) ∈ [0, 1/4] (even in z, decreasing in |z|):
  σ′ = p,   σ″ = p(1 − 2s),   σ‴ = p(1 − 6p)   (σ‴ max 1/24 at p = 1/12, min −1/8 at p = 1/4)
* softplus: σ′ = sigmoid, σ″ = sigmoid′, σ‴ = sigmoid″.
* square: σ = z², σ′ = 2z, σ″ = 2, σ‴ = 0.   identity: 1, 0, 0.

Ranges of σ″ (odd, non-monotone) are taken from its extremes: tanh″ has extremes
∓4/(3√3) at z = ±atanh(1/√3); sigmoid″ has extremes ±1/(6√3) at z = ∓log(2 + √3).
We evaluate at the interval's endpoints and include an extreme when the interval may contain
its abscissa (tested with a widened abscissa, so borderline cases include it).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from abfcert.interval import elementary as ev
from abfcert.interval.core import Interval, mul, square, sub
from abfcert.interval.rounding import F64, down, up

SMOOTH = ("tanh", "softplus", "sigmoid", "identity", "square")
"""Activations allowed in barrier networks (C¹, so L_f B exists)."""
CONTROLLER_ONLY = ("relu", "abs")
ALL = SMOOTH + CONTROLLER_ONLY


def _even_mag(t: Interval) -> tuple[F64, F64]:
    """Range of |t| over ``t``: (min |t|, max |t|)."""
    a = ev.abs_(t)
    return a.lo, a.hi


def _range_from_points(
    lo_pts: list[F64], hi_pts: list[F64], extras: list[tuple[np.ndarray, float, float]]
) -> Interval:
    lo = np.minimum.reduce(lo_pts)
    hi = np.maximum.reduce(hi_pts)
    for mask, e_lo, e_hi in extras:
        lo = np.where(mask, np.minimum(lo, e_lo), lo)
        hi = np.where(mask, np.maximum(hi, e_hi), hi)
    return Interval(lo, hi)


# ------------------------------------------------------------------------------------ tanh
def _tanh_t(z: Interval) -> Interval:
    return ev.tanh(z)


def tanh_d1(z: Interval) -> Interval:
    mlo, mhi = _even_mag(_tanh_t(z))
    mhi = np.minimum(mhi, 1.0)
    lo = np.maximum(down(1.0 - up(mhi * mhi)), 0.0)
    hi = np.minimum(up(1.0 - down(mlo * mlo)), 1.0)
    return Interval(lo, hi)


_TANH2_Z = math.atanh(1.0 / math.sqrt(3.0))  # abscissa of the extremes of tanh″
_TANH2_EXT = 4.0 / (3.0 * math.sqrt(3.0))
_EXT_GUARD = 1e-6


def _tanh_d2_point(t: Interval) -> Interval:
    """−2t(1 − t²) from an enclosure of t."""
    one_minus = sub(Interval.exact(1, t.shape), square(t))
    return mul(Interval.exact(-2, t.shape), mul(t, one_minus))


def tanh_d2(z: Interval) -> Interval:
    # tanh″ is odd with its maximum +4/(3√3) at −a and minimum −4/(3√3) at +a, a = atanh(1/√3),
    # and monotone on each of (−∞, −a], [−a, a], [a, ∞): endpoints plus contained extremes.
    t_lo = _tanh_d2_point(_tanh_t(Interval(z.lo, z.lo)))
    t_hi = _tanh_d2_point(_tanh_t(Interval(z.hi, z.hi)))
    a_lo, a_hi = _TANH2_Z * (1 - _EXT_GUARD), _TANH2_Z * (1 + _EXT_GUARD)
    has_min = (z.lo <= a_hi) & (z.hi >= a_lo)
    has_max = (z.lo <= -a_lo) & (z.hi >= -a_hi)
    e_hi = math.nextafter(_TANH2_EXT * (1 + 1e-12), math.inf)
    r = _range_from_points(
        [t_lo.lo, t_hi.lo], [t_lo.hi, t_hi.hi], [(has_min, -e_hi, -e_hi), (has_max, e_hi, e_hi)]
    )
    return Interval(np.maximum(r.lo, -e_hi), np.minimum(r.hi, e_hi))


def _tanh_d3_of_q(q: Interval) -> Interval:
    """σ‴ = −2 + 8q − 6q² on q ∈ [q.lo, q.hi] ⊂ [0, 1]; increasing up to q = 2/3."""

    def p(x: F64) -> Interval:
        qi = Interval(x, x)
        return sub(mul(Interval.exact(8, x.shape), qi), Interval.exact(2, x.shape)) - mul(
            Interval.exact(6, x.shape), square(qi)
        )

    a, b = p(q.lo), p(q.hi)
    has_max = (q.lo <= 2.0 / 3.0 + 1e-9) & (q.hi >= 2.0 / 3.0 - 1e-9)
    two_thirds_hi = math.nextafter(2.0 / 3.0 + 1e-12, math.inf)
    r = _range_from_points([a.lo, b.lo], [a.hi, b.hi], [(has_max, -2.0, two_thirds_hi)])
    return Interval(np.maximum(r.lo, -2.0), np.minimum(r.hi, two_thirds_hi))


def tanh_d3(z: Interval) -> Interval:
    mlo, mhi = _even_mag(_tanh_t(z))
    mhi = np.minimum(mhi, 1.0)
    q = Interval(np.maximum(down(mlo * mlo), 0.0), np.minimum(up(mhi * mhi), 1.0))
    return _tanh_d3_of_q(q)


# Fast tanh paths: one library tanh per bound, then float formulas padded by absolute slacks.
# With e = 2⁻⁴⁴ + FLOOR the library error (|t| ≤ 1) and |t| ≤ 1 + e:
#  * 1 − t² has |d/dt| ≤ 2.01 and float error ≤ 2u;
#  * −2t(1 − t²) has |d/dt| ≤ 4.01 and float error ≤ 4u;
#  * −2 + 8q − 6q² on q ∈ [0, 1] has |d/dq| ≤ 8 and float error ≤ 32u, q itself ± u.
# Over z the derivatives are Lipschitz: |tanh′| ≤ 1, |tanh″| ≤ 0.77, |tanh‴| ≤ 2.
_E = 2.0**-44 + 2.0**-52
"""Library tanh error (``TRANSCENDENTAL_REL``·|t| + FLOOR, |t| ≤ 1) plus the rounding of the
subtraction ``t − E`` itself (≤ 2⁻⁵³ for |t| ≤ 1): a lower bound ``fl(t − E)`` stays ≤ tanh."""
_PAD_D1 = 2.02 * _E + 2.0**-51
_PAD_D2 = 4.02 * _E + 2.0**-50
_PAD_D3 = 2.0**-46


def _tanh_value(z: Interval) -> Interval:
    """tanh over z from two library calls, padded by the absolute slack E (|tanh| ≤ 1)."""
    lo = np.tanh(z.lo)  # the in-place steps below round exactly as max(tanh − E, −1) etc.
    lo -= _E
    np.maximum(lo, -1.0, out=lo)
    hi = np.tanh(z.hi)
    hi += _E
    np.minimum(hi, 1.0, out=hi)
    return Interval(lo, hi)


def _tanh_d1_from_value(t: Interval) -> Interval:
    """tanh′ = 1 − t² from an enclosure t of tanh(z): even, decreasing in |t|.

    With ``big = max(|t|)`` and ``small = min(|t|)`` (0 when t straddles 0):
    ``[max(1 − big² − pad, 0), min(1 − small² + pad, 1)]``, evaluated in place."""
    big = np.abs(t.lo)
    np.maximum(big, np.abs(t.hi), out=big)
    small = np.negative(t.hi)
    np.maximum(small, t.lo, out=small)
    np.maximum(small, 0.0, out=small)
    big *= big
    np.subtract(1.0, big, out=big)
    big -= _PAD_D1
    np.maximum(big, 0.0, out=big)
    small *= small
    np.subtract(1.0, small, out=small)
    small += _PAD_D1
    np.minimum(small, 1.0, out=small)
    return Interval(big, small)


def _tanh_d1(z: Interval) -> Interval:
    return _tanh_d1_from_value(_tanh_value(z))


def _finite(z: Interval) -> bool:
    """Whether every bound is finite (then every fast-path result below is finite too)."""
    return bool(np.isfinite(z.lo).all() and np.isfinite(z.hi).all())


def _tanh_centre(z: Interval) -> Triple:
    # zm need not lie in [lo, hi]: the half-width w covers [lo, hi] around any zm
    zm = 0.5 * z.lo + 0.5 * z.hi
    w = np.maximum(zm - z.lo, z.hi - zm) * (1.0 + 2.0**-50)
    tm = np.tanh(zm)
    v = Interval(np.maximum(tm - (w + _E), -1.0), np.minimum(tm + (w + _E), 1.0))
    d1m = 1.0 - tm * tm
    pad1 = 0.7699 * w + _PAD_D1
    d1 = Interval(np.maximum(d1m - pad1, 0.0), np.minimum(d1m + pad1, 1.0))
    d2m = -2.0 * tm * d1m
    pad2 = 2.0 * w + _PAD_D2
    d2 = Interval(d2m - pad2, d2m + pad2)
    if _finite(z):
        return v, d1, d2
    return _finite_or_entire(v), _finite_or_entire(d1), _finite_or_entire(d2)


def _finite_or_entire(x: Interval) -> Interval:
    bad = ~(np.isfinite(x.lo) & np.isfinite(x.hi))
    if bad.any():
        return Interval(np.where(bad, -np.inf, x.lo), np.where(bad, np.inf, x.hi))
    return x


def _tanh_box(z: Interval) -> Triple:
    tl = np.maximum(np.tanh(z.lo) - _E, -1.0)
    th = np.minimum(np.tanh(z.hi) + _E, 1.0)
    big = np.maximum(-tl, th)
    small = np.maximum(np.maximum(tl, -th), 0.0)
    d1 = Interval(
        np.maximum(1.0 - big * big - _PAD_D1, 0.0), np.minimum(1.0 - small * small + _PAD_D1, 1.0)
    )
    ql, qh = small * small, big * big

    def p(q: F64) -> F64:
        return -2.0 + q * (8.0 - 6.0 * q)

    pl, ph = p(ql), p(qh)
    has_max = (ql <= 2.0 / 3.0 + 1e-9) & (qh >= 2.0 / 3.0 - 1e-9)
    d3_hi = np.where(has_max, 2.0 / 3.0, np.maximum(pl, ph)) + _PAD_D3
    d3_lo = np.minimum(pl, ph) - _PAD_D3
    d3 = Interval(np.maximum(d3_lo, -2.0), np.minimum(d3_hi, 2.0 / 3.0 + _PAD_D3))
    if not np.isnan(z.lo).any() and not np.isnan(z.hi).any():  # tanh(±inf) = ±1: all finite
        return Interval(tl, th), d1, d3
    return _finite_or_entire(Interval(tl, th)), _finite_or_entire(d1), _finite_or_entire(d3)


# --------------------------------------------------------------------------------- sigmoid
def _sigmoid_p(z: Interval) -> Interval:
    """p = s(1 − s) = σ′(z): even in z, decreasing in |z|, values in (0, 1/4]."""
    az = ev.abs_(z)
    s_far = ev.sigmoid(Interval(az.hi, az.hi))  # s at the largest |z| (≥ 1/2)
    s_near = ev.sigmoid(Interval(az.lo, az.lo))
    p_lo = mul(s_far, sub(Interval.exact(1, z.shape), s_far)).lo
    p_hi = mul(s_near, sub(Interval.exact(1, z.shape), s_near)).hi
    return Interval(np.maximum(p_lo, 0.0), np.minimum(p_hi, 0.25))


def sigmoid_d1(z: Interval) -> Interval:
    return _sigmoid_p(z)


_SIG2_Z = math.log(2.0 + math.sqrt(3.0))  # abscissa of the extremes of sigmoid″
_SIG2_EXT = 1.0 / (6.0 * math.sqrt(3.0))


def _sigmoid_d2_at(x: F64) -> Interval:
    s = ev.sigmoid(Interval(x, x))
    one = Interval.exact(1, x.shape)
    p = mul(s, sub(one, s))
    return mul(p, sub(one, mul(Interval.exact(2, x.shape), s)))


def sigmoid_d2(z: Interval) -> Interval:
    # odd; maximum +1/(6√3) at z = −log(2+√3), minimum at +log(2+√3)
    a, b = _sigmoid_d2_at(z.lo), _sigmoid_d2_at(z.hi)
    a_lo, a_hi = _SIG2_Z * (1 - _EXT_GUARD), _SIG2_Z * (1 + _EXT_GUARD)
    has_min = (z.lo <= a_hi) & (z.hi >= a_lo)
    has_max = (z.lo <= -a_lo) & (z.hi >= -a_hi)
    e = math.nextafter(_SIG2_EXT * (1 + 1e-12), math.inf)
    r = _range_from_points([a.lo, b.lo], [a.hi, b.hi], [(has_min, -e, -e), (has_max, e, e)])
    return Interval(np.maximum(r.lo, -e), np.minimum(r.hi, e))


def sigmoid_d3(z: Interval) -> Interval:
    """σ‴ = p(1 − 6p) over p ∈ p(z): maximum 1/24 at p = 1/12, minimum −1/8 at p = 1/4."""
    p = _sigmoid_p(z)

    def g(x: F64) -> Interval:
        pi_ = Interval(x, x)
        return mul(pi_, sub(Interval.exact(1, x.shape), mul(Interval.exact(6, x.shape), pi_)))

    a, b = g(p.lo), g(p.hi)
    has_max = (p.lo <= 1.0 / 12.0 + 1e-9) & (p.hi >= 1.0 / 12.0 - 1e-9)
    e = math.nextafter(1.0 / 24.0 + 1e-12, math.inf)
    r = _range_from_points([a.lo, b.lo], [a.hi, b.hi], [(has_max, -0.125, e)])
    return Interval(np.maximum(r.lo, -0.125), np.minimum(r.hi, e))


# ------------------------------------------------------------------------------ the table
def _zero(z: Interval) -> Interval:
    return Interval(np.zeros_like(z.lo), np.zeros_like(z.hi))


def _one(z: Interval) -> Interval:
    return Interval(np.ones_like(z.lo), np.ones_like(z.hi))


def _square_value(z: Interval) -> Interval:
    return square(z)


def _square_d1(z: Interval) -> Interval:
    # exact scaling by 2; an overflowed lower (upper) bound is replaced by the largest
    # (smallest) float, which still bounds the true 2z
    big = float(np.finfo(np.float64).max)
    lo, hi = 2.0 * z.lo, 2.0 * z.hi
    return Interval(np.where(lo == np.inf, big, lo), np.where(hi == -np.inf, -big, hi))


def _const2(z: Interval) -> Interval:
    return Interval(np.full_like(z.lo, 2.0), np.full_like(z.hi, 2.0))


def _relu_d1(z: Interval) -> Interval:
    # derivative (a.e.); only used for controllers' IBP Jacobians, never in proofs of C¹ maps
    # the subdifferential [0, 1] wherever the interval reaches the kink at 0
    return Interval(np.where(z.lo > 0, 1.0, 0.0), np.where(z.hi >= 0, 1.0, 0.0))


def _sign_range(z: Interval) -> Interval:
    # the (sub)derivative of |z|: ±1 away from 0, [−1, 1] on intervals that reach 0
    return Interval(np.where(z.lo > 0, 1.0, -1.0), np.where(z.hi < 0, -1.0, 1.0))


Triple = tuple[Interval, Interval, Interval]


@dataclass(frozen=True)
class Activation:
    """An activation with interval enclosures of its value and derivatives.

    ``centre(z)`` returns (σ, σ′, σ″) over ``z`` and ``box(z)`` returns (σ, σ′, σ‴); both are
    sound for any interval, but ``centre`` may be tuned for narrow ones and ``box`` for wide
    ones (the Taylor bounds call them on the centre point and on the cell)."""

    name: str
    value: Callable[[Interval], Interval]
    d1: Callable[[Interval], Interval]
    d2: Callable[[Interval], Interval] | None
    d3: Callable[[Interval], Interval] | None
    point: Callable[[F64], F64]
    fast_centre: Callable[[Interval], Triple] | None = None
    fast_box: Callable[[Interval], Triple] | None = None
    d1_from_value: Callable[[Interval], Interval] | None = None
    """σ′ from an enclosure of σ(z) (tanh: 1 − σ²), saving the library calls."""

    def centre(self, z: Interval) -> Triple:
        if self.fast_centre is not None:
            return self.fast_centre(z)
        assert self.d2 is not None
        return self.value(z), self.d1(z), self.d2(z)

    def box(self, z: Interval) -> Triple:
        if self.fast_box is not None:
            return self.fast_box(z)
        assert self.d3 is not None
        return self.value(z), self.d1(z), self.d3(z)


def _np_softplus(x: F64) -> F64:
    return np.logaddexp(0.0, x)


def _np_sigmoid(x: F64) -> F64:
    return 0.5 * (1.0 + np.tanh(0.5 * x))


ACTIVATIONS: dict[str, Activation] = {
    "tanh": Activation(
        "tanh",
        _tanh_value,
        _tanh_d1,
        tanh_d2,
        tanh_d3,
        np.tanh,
        _tanh_centre,
        _tanh_box,
        _tanh_d1_from_value,
    ),
    "sigmoid": Activation("sigmoid", ev.sigmoid, sigmoid_d1, sigmoid_d2, sigmoid_d3, _np_sigmoid),
    "softplus": Activation(
        "softplus", ev.softplus, ev.sigmoid, sigmoid_d1, sigmoid_d2, _np_softplus
    ),
    "identity": Activation("identity", lambda z: z, _one, _zero, _zero, lambda x: x),
    "square": Activation("square", _square_value, _square_d1, _const2, _zero, np.square),
    "relu": Activation("relu", ev.relu, _relu_d1, None, None, lambda x: np.maximum(x, 0.0)),
    "abs": Activation("abs", ev.abs_, _sign_range, None, None, np.abs),
}


def get(name: str) -> Activation:
    return ACTIVATIONS[name]


__all__ = ["ACTIVATIONS", "ALL", "CONTROLLER_ONLY", "SMOOTH", "Activation", "get"]
