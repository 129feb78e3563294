"""Chord-slope linearisations of functions of known convexity (the min-range form).

For φ over an interval R = [l, u] and a slope k, the error ``e(t) = φ(t) − k t`` is bounded over
R piece by piece, on the pieces where φ″ keeps one sign (between its inflection points):

* on a piece [a, b] where φ is concave, e is concave: its minimum is at an end, and every
  tangent lies above φ, so for any x₀ ∈ [a, b] and t ∈ [a, b]
  ``e(t) ≤ φ(x₀) + φ′(x₀)(t − x₀) − k t``, a linear function of t, largest at a or b;
* where φ is convex, the same with the inequalities reversed;
* on a small guard interval G around each inflection point (whose float may be off the real
  one by an ulp or so) the interval ``φ(G) − k G``.

Then ``φ(x) = k x + e`` with ``e ∈ [min e, max e]`` for every x ∈ R: an affine form of φ(x) whose
remainder is about a quarter of the mean-value form's on a one-signed piece (the chord slope k
makes the error equal at both ends). Every value above is an interval evaluation at a point,
so the bound is sound whatever floats k and x₀ are; they only decide how tight it is. x₀ is the
float where φ′(x₀) ≈ k on the piece (φ′ is monotone there), by a few Newton steps clipped to it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from abfcert.interval.core import Interval, add, mul, sub
from abfcert.interval.rounding import F64

IntervalFn = Callable[[Interval], Interval]
PointFn = Callable[[F64], F64]

NEWTON_STEPS = 3
INFLECTION_GUARD = 1e-9
"""Half-width of the guard interval around an inflection point given as a rounded float."""


@dataclass(frozen=True)
class Curvature:
    """Where φ is convex or concave: φ″ changes sign exactly at ``inflections`` (ascending; the
    real points, within :data:`INFLECTION_GUARD` of these floats unless ``exact``), and
    φ″ ≥ 0 left of the first one when ``convex_first``. ``point``, ``d1``, ``d2`` are float
    φ, φ′, φ″ (they choose the slope and the tangent points; soundness never rests on them)."""

    inflections: tuple[float, ...]
    convex_first: bool
    point: PointFn
    d1: PointFn
    d2: PointFn
    exact: bool = False

    def pieces(self) -> list[tuple[float, float, bool]]:
        """The pieces ``(left, right, convex)`` between the guard intervals."""
        g = 0.0 if self.exact else INFLECTION_GUARD
        ends = [-math.inf, *self.inflections, math.inf]
        out = []
        for j in range(len(ends) - 1):
            left = ends[j] + g if j else -math.inf
            right = ends[j + 1] - g if j + 1 < len(ends) - 1 else math.inf
            out.append((left, right, self.convex_first == (j % 2 == 0)))
        return out

    def guards(self) -> list[tuple[float, float]]:
        g = 0.0 if self.exact else INFLECTION_GUARD
        return [(c - g, c + g) for c in self.inflections]


def _pt(x: F64) -> Interval:
    return Interval(x, x)


def _error_at(value: IntervalFn, k: Interval, t: F64) -> Interval:
    """``φ(t) − k t`` at the points t."""
    return sub(value(_pt(t)), mul(k, _pt(t)))


def _tangent_point(shape: Curvature, k: F64, a: F64, b: F64) -> F64:
    """A float in [a, b] where φ′ is about k (Newton from the middle, clipped)."""
    x = 0.5 * a + 0.5 * b
    with np.errstate(all="ignore"):
        for _ in range(NEWTON_STEPS):
            step = (shape.d1(x) - k) / shape.d2(x)
            x = np.clip(np.where(np.isfinite(step), x - step, x), a, b)
    return x


def _piece(
    value: IntervalFn, d1: IntervalFn, shape: Curvature, k: F64, a: F64, b: F64, convex: bool
) -> tuple[F64, F64]:
    """Bounds of e over [a, b] (rows with a ≤ b) on a piece where φ is convex or concave."""
    kk = _pt(k)
    ea, eb = _error_at(value, kk, a), _error_at(value, kk, b)
    x0 = _pt(_tangent_point(shape, k, a, b))
    base, slope = value(x0), sub(d1(x0), kk)
    # the tangent at x₀ less k t: φ(x₀) − k x₀ + (φ′(x₀) − k)(t − x₀), at t = a and t = b
    at_x0 = sub(base, mul(kk, x0))
    ta = add(at_x0, mul(slope, sub(_pt(a), x0)))
    tb = add(at_x0, mul(slope, sub(_pt(b), x0)))
    if convex:  # e convex: largest at an end, above its tangent
        return np.minimum(ta.lo, tb.lo), np.maximum(ea.hi, eb.hi)
    return np.minimum(ea.lo, eb.lo), np.maximum(ta.hi, tb.hi)


def chord_error(
    value: IntervalFn, d1: IntervalFn, shape: Curvature, lo: F64, hi: F64, k: F64
) -> Interval:
    """An interval containing ``φ(t) − k t`` for every t ∈ [lo, hi] (elementwise); entire
    where the bounds are not finite."""
    shape_out = lo.shape
    finite = (np.isfinite(lo) & np.isfinite(hi) & np.isfinite(k)).ravel()
    lo, hi, k = lo.ravel(), hi.ravel(), k.ravel()
    e_lo = np.full(lo.shape, np.inf)
    e_hi = np.full(lo.shape, -np.inf)
    for left, right, convex in shape.pieces():  # each on the elements whose range meets it
        a, b = np.maximum(lo, left), np.minimum(hi, right)
        on = np.nonzero(finite & (a <= b))[0]
        if on.size:
            p_lo, p_hi = _piece(value, d1, shape, k[on], a[on], b[on], convex)
            e_lo[on] = np.minimum(e_lo[on], p_lo)
            e_hi[on] = np.maximum(e_hi[on], p_hi)
    for left, right in shape.guards():
        a, b = np.maximum(lo, left), np.minimum(hi, right)
        on = np.nonzero(finite & (a <= b))[0]
        if on.size:
            box = Interval(a[on], b[on])
            g = sub(value(box), mul(_pt(k[on]), box))
            e_lo[on] = np.minimum(e_lo[on], g.lo)
            e_hi[on] = np.maximum(e_hi[on], g.hi)
    bad = ~(finite & np.isfinite(e_lo) & np.isfinite(e_hi))
    e_lo, e_hi = np.where(bad, -np.inf, e_lo), np.where(bad, np.inf, e_hi)
    return Interval(e_lo.reshape(shape_out), e_hi.reshape(shape_out))


def chord_slope(shape: Curvature, lo: F64, hi: F64) -> F64:
    """The float slope of φ's chord over [lo, hi] (φ′ at the middle for a point; 0 when not
    finite)."""
    with np.errstate(all="ignore"):
        k = (shape.point(hi) - shape.point(lo)) / (hi - lo)
        k = np.where(hi > lo, k, shape.d1(0.5 * lo + 0.5 * hi))
    return np.where(np.isfinite(k), k, 0.0)


def _tanh_d1(x: F64) -> F64:
    t = np.tanh(x)
    return 1.0 - t * t


def _tanh_d2(x: F64) -> F64:
    t = np.tanh(x)
    return -2.0 * t * (1.0 - t * t)


def _tanh_d3(x: F64) -> F64:
    t = np.tanh(x)
    return 2.0 * (1.0 - t * t) * (3.0 * t * t - 1.0)


def _atan_d1(x: F64) -> F64:
    return 1.0 / (1.0 + x * x)


def _atan_d2(x: F64) -> F64:
    return -2.0 * x / (1.0 + x * x) ** 2


TANH = Curvature((0.0,), True, np.tanh, _tanh_d1, _tanh_d2, exact=True)
"""tanh: tanh″ = −2 tanh (1 − tanh²), convex left of 0, concave right of it."""
ATAN = Curvature((0.0,), True, np.arctan, _atan_d1, _atan_d2, exact=True)
"""atan: atan″ = −2t/(1 + t²)², convex left of 0, concave right of it."""
TANH_D1 = Curvature(
    (-math.atanh(1.0 / math.sqrt(3.0)), math.atanh(1.0 / math.sqrt(3.0))),
    True,
    _tanh_d1,
    _tanh_d2,
    _tanh_d3,
)
"""tanh′ = 1 − tanh²: its second derivative 2(1 − tanh²)(3 tanh² − 1) changes sign where
tanh² = 1/3, at ±atanh(1/√3) (the float is within an ulp or two of it; the guard covers that):
convex outside, concave between."""
