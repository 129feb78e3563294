"""First-order affine forms with an interval remainder (affine arithmetic), sound in float64.

A form over K noise symbols ``ε ∈ [−1, 1]^K`` stands for every real function of ε within

    x = c + Σ_k a_k ε_k + e,   e ∈ [e_lo, e_hi],

elementwise over arrays: ``c``, ``e`` of shape (N, *S), ``a`` of shape (N, *S, K). Sums,
products and affine maps keep the part linear in ε and move every higher-order term into e, so
quantities computed from one box stay correlated: ``x − x`` is 0 up to rounding, where interval
arithmetic gives twice x's width.

Soundness. Every operation first encloses the exact new centre and coefficients in intervals
with the outward-rounded operations of :mod:`abfcert.interval.core` (and the a-priori matrix
bounds of :mod:`abfcert.interval.affine`), then :func:`collapse` picks floats inside those
intervals and adds the distances to the remainder:
``ĉ + Σ â_k ε_k ⊆ c + Σ a_k ε_k + (ĉ − c) + Σ_k |â_k − a_k| · [−1, 1]``.
Nonlinear functions use the mean-value theorem about the centre ``t₀``:
``φ(x) ∈ φ(t₀) + φ′(t₀)(x − t₀) + (φ′(R) − φ′(t₀))(R − t₀)``, R the form's range; where that
is wider than the interval ``φ(R)``, the form becomes the constant ``φ(R)``. For a function
whose convexity is known (tanh, atan, tanh′) the chord-slope form of :mod:`.chord` is built
too, and the one with the narrower remainder kept. ReLU uses the
chord relaxation ``λx + [0, μ]`` (DeepZ). A form with a non-finite part means "unknown".
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from abfcert.interval.affine import AffineLayer, affine_bounds
from abfcert.interval.chord import Curvature, chord_error, chord_slope
from abfcert.interval.core import Interval, add, mul, square, sub
from abfcert.interval.rounding import F64, INF, gamma, up

Fn = Callable[[Interval], Interval]


@dataclass(frozen=True)
class Form:
    """``c + a·ε + e`` (see the module docstring)."""

    c: F64
    a: F64
    e: Interval

    @property
    def n_symbols(self) -> int:
        return int(self.a.shape[-1])

    def take(self, rows: np.ndarray) -> Form:
        """The rows (leading axis) ``rows``."""
        return Form(self.c[rows], self.a[rows], Interval(self.e.lo[rows], self.e.hi[rows]))

    def column(self, key: int | list[int]) -> Form:
        """Column(s) of a form of shape (N, n): shape (N,) for an index, (N, k) for a list."""
        return Form(self.c[:, key], self.a[:, key, :], self.e[:, key])


def _radius_sum(a: F64) -> F64:
    """An upper bound of ``Σ_k |a_k|`` (the ε part's half-width), summed over the last axis."""
    k = a.shape[-1]
    return up(np.abs(a).sum(axis=-1) * (1.0 + 2.0 * gamma(k + 1)))


def collapse(c: Interval, a: Interval, e: Interval) -> Form:
    """The form ``c + a·ε + e`` with interval centre and coefficients, made a point form whose
    centre is the middle of its range (the remainder's midpoint moves into it, so that the
    mean-value forms of later functions expand about the middle)."""
    with np.errstate(invalid="ignore", over="ignore"):  # an infinite part: "unknown" below
        am = a.mid
        ra = _radius_sum(np.maximum(up(a.hi - am), up(am - a.lo)))
        full = add(add(c, e), Interval(-ra, ra))  # everything but a·ε
        cm = full.mid
        rest = sub(full, Interval(cm, cm))
    bad = ~(np.isfinite(cm) & np.isfinite(am).all(axis=-1) & rest.is_finite())
    if bad.any():
        cm = np.where(bad, 0.0, cm)
        am = np.where(bad[..., None], 0.0, am)
        rest = Interval(np.where(bad, -INF, rest.lo), np.where(bad, INF, rest.hi))
    return Form(cm, am, rest)


def from_box(lo: F64, hi: F64) -> Form:
    """The box ``[lo, hi]`` (shape (N, n)) as a form with one symbol per column."""
    with np.errstate(invalid="ignore", over="ignore"):  # an infinite box: "unknown"
        c = np.clip(0.5 * lo + 0.5 * hi, lo, hi)
        r = np.maximum(up(hi - c), up(c - lo))
    n = lo.shape[1]
    a = np.zeros((*lo.shape, n))
    idx = np.arange(n)
    a[:, idx, idx] = r
    z = np.zeros_like(lo)
    return collapse(Interval(c, c), Interval(a, a), Interval(z, z))


def constant(x: Interval, n_symbols: int) -> Form:
    """An interval as a form with no ε part."""
    z = np.zeros((*x.shape, n_symbols))
    return collapse(x, Interval(z, z), Interval(np.zeros(x.shape), np.zeros(x.shape)))


def range_of(x: Form) -> Interval:
    """An interval enclosing every value of the form."""
    s = _radius_sum(x.a)
    return add(add(Interval(x.c, x.c), Interval(-s, s)), x.e)


def _point(x: F64) -> Interval:
    return Interval(x, x)


def _broadcast(k: Interval, shape: tuple[int, ...]) -> Interval:
    """``k`` broadcast to ``shape``; a point stays a point (one array as both bounds), for
    :func:`~abfcert.interval.core.mul`'s point case."""
    lo = np.broadcast_to(k.lo, shape)
    return Interval(lo, lo) if k.lo is k.hi else Interval(lo, np.broadcast_to(k.hi, shape))


def _trailing(k: Interval) -> Interval:
    """``k`` with a trailing axis (to scale coefficients), a point staying a point."""
    lo = k.lo[..., None]
    return Interval(lo, lo) if k.lo is k.hi else Interval(lo, k.hi[..., None])


def plus(x: Form, y: Form) -> Form:
    return collapse(add(_point(x.c), _point(y.c)), add(_point(x.a), _point(y.a)), add(x.e, y.e))


def negate(x: Form) -> Form:
    return Form(-x.c, -x.a, Interval(-x.e.hi, -x.e.lo))


def shift(x: Form, k: Interval) -> Form:
    """``x + k`` for an interval ``k`` broadcastable to the centre."""
    return collapse(add(_point(x.c), k), _point(x.a), x.e)


def scale(x: Form, k: Interval) -> Form:
    """``k · x`` for an interval ``k`` broadcastable to the centre."""
    kk = _broadcast(k, x.c.shape)
    ka = _trailing(kk)
    return collapse(mul(kk, _point(x.c)), mul(ka, _point(x.a)), mul(kk, x.e))


def times(x: Form, y: Form) -> Form:
    """``x · y``: ``c_x c_y + (c_x a_y + c_y a_x)·ε`` and the rest in the remainder."""
    cx, cy = _point(x.c), _point(y.c)
    a = add(mul(_trailing(cx), _point(y.a)), mul(_trailing(cy), _point(x.a)))
    sx, sy = _radius_sum(x.a), _radius_sum(y.a)
    rx = add(Interval(-sx, sx), x.e)
    ry = add(Interval(-sy, sy), y.e)
    e = add(add(mul(cx, y.e), mul(cy, x.e)), mul(rx, ry))
    return collapse(mul(cx, cy), a, e)


def squared(x: Form) -> Form:
    """``x²``, its remainder ``2 c e + (a·ε + e)²`` never negative in the square."""
    c = _point(x.c)
    two_c = mul(Interval.exact(2, x.c.shape), c)
    a = mul(_trailing(two_c), _point(x.a))
    s = _radius_sum(x.a)
    e = add(mul(two_c, x.e), square(add(Interval(-s, s), x.e)))
    return collapse(square(c), a, e)


FALLBACK_RATIO = 2.0
"""A form is replaced by the interval of its function's range only when its own range is this
many times wider: near the centre the mean-value form is a little wider than the interval
(its remainder adds to the first-order part), but its linear part is what later cancels."""


def _narrower(x: Form, fallback: Interval) -> Form:
    """Per element, the form, or the constant ``fallback`` where the form's range is more than
    :data:`FALLBACK_RATIO` times wider (or unknown)."""
    r = range_of(x)
    worse = ~((r.hi - r.lo) <= FALLBACK_RATIO * (fallback.hi - fallback.lo))
    return where(worse, constant(fallback, x.n_symbols), x) if worse.any() else x


def where(mask: np.ndarray, x: Form, y: Form) -> Form:
    """Per element, ``x`` where ``mask`` holds, else ``y`` (forms of one shape)."""
    return Form(
        np.where(mask, x.c, y.c),
        np.where(mask[..., None], x.a, y.a),
        Interval(np.where(mask, x.e.lo, y.e.lo), np.where(mask, x.e.hi, y.e.hi)),
    )


def apply(x: Form, value: Fn, d1: Fn, shape: Curvature | None = None) -> Form:
    """``φ(x)`` for a C¹ function given by interval enclosures of φ and φ′ (mean-value form).
    With φ's ``shape`` (where it is convex or concave) also its chord-slope form
    ``k x + [e]`` (:mod:`abfcert.interval.chord`), and per element the form of the two with
    the narrower remainder."""
    r = range_of(x)
    t0 = _point(x.c)
    v0, d0 = value(t0), d1(t0)
    slope = sub(d1(r), d0)
    e = add(mul(d0, x.e), mul(slope, sub(r, t0)))
    a = mul(_trailing(d0), _point(x.a))
    out = collapse(v0, a, e)
    if shape is not None:
        k = chord_slope(shape, r.lo, r.hi)
        y = scale(x, _point(k))
        err = chord_error(value, d1, shape, r.lo, r.hi, k)
        ch = collapse(_point(y.c), _point(y.a), add(y.e, err))
        better = (ch.e.hi - ch.e.lo) < (out.e.hi - out.e.lo)  # NaN: False
        out = where(better, ch, out) if better.any() else out
    return _narrower(out, value(r))


def relu(x: Form) -> Form:
    """``max(x, 0)``: itself, 0, or ``λx + [0, μ]`` with ``λ = u/(u − l)`` where R = [l, u]
    straddles 0 (``λx ≤ relu(x) ≤ λx + μ`` for any λ ∈ [0, 1] and ``μ ≥ (1 − λ)u, −λl``)."""
    r = range_of(x)
    pos, neg = r.lo >= 0.0, r.hi <= 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.clip(r.hi / (r.hi - r.lo), 0.0, 1.0)
    lam = np.where(pos, 1.0, np.where(neg | ~np.isfinite(lam), 0.0, lam))
    lam_i = _point(lam)
    mu = np.maximum(
        mul(sub(Interval.exact(1, lam.shape), lam_i), _point(r.hi)).hi,
        mul(-lam_i, _point(r.lo)).hi,
    )
    mu = np.where(pos | neg, 0.0, np.maximum(mu, 0.0))
    y = scale(x, lam_i)
    return collapse(_point(y.c), _point(y.a), add(y.e, Interval(np.zeros_like(mu), mu)))


def linear(x: Form, with_bias: AffineLayer, without_bias: AffineLayer) -> Form:
    """``W x + b`` along the trailing state axis (x of shape (N, n), result (N, m)); the two
    layers hold the same W, with and without the bias."""
    n_rows, n_in, k = x.a.shape
    c_lo, c_hi = affine_bounds(with_bias, x.c, x.c)
    flat = np.ascontiguousarray(x.a.transpose(0, 2, 1).reshape(n_rows * k, n_in))
    a_lo, a_hi = affine_bounds(without_bias, flat, flat)
    m = a_lo.shape[1]
    a_lo = a_lo.reshape(n_rows, k, m).transpose(0, 2, 1)
    a_hi = a_hi.reshape(n_rows, k, m).transpose(0, 2, 1)
    e_lo, e_hi = affine_bounds(without_bias, x.e.lo, x.e.hi)
    return collapse(Interval(c_lo, c_hi), Interval(a_lo, a_hi), Interval(e_lo, e_hi))


def stack(forms: list[Form]) -> Form:
    """Forms of shape (N,) side by side as one form of shape (N, len(forms))."""
    return Form(
        np.stack([f.c for f in forms], axis=1),
        np.stack([f.a for f in forms], axis=1),
        Interval(np.stack([f.e.lo for f in forms], axis=1), np.stack([f.e.hi for f in forms], 1)),
    )


def total(forms: list[Form]) -> Form:
    """The sum of forms of one shape."""
    acc = forms[0]
    for f in forms[1:]:
        acc = plus(acc, f)
    return acc
