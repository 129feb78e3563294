"""Vectorised float64 intervals ``[lo, hi]`` with outward-rounded arithmetic.

An :class:`Interval` holds two float64 arrays of one shape. Every operation returns an
interval that contains the exact real result for every choice of reals in the operands.
Unknown results are ``[−inf, +inf]``; a NaN bound never survives an operation (it is replaced
by the infinite bound on its side, which is always an enclosure).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Union

import numpy as np
from numpy.typing import ArrayLike

from abfcert.interval.rounding import F64, INF, down, up

Operand = Union["Interval", float, int]


def _f64(x: ArrayLike) -> F64:
    return np.asarray(x, dtype=np.float64)


def sanitize(lo: F64, hi: F64) -> tuple[F64, F64]:
    """Make bounds enclosures of real numbers: a NaN bound (from inf − inf, 0 × inf, or an
    outward step applied to an overflowed value) becomes the infinite bound on its side."""
    # fmax/fmin return the other operand for a NaN one, and x itself for every other x
    return np.fmax(lo, -INF), np.fmin(hi, INF)


@dataclass(frozen=True, slots=True)
class Interval:
    """Elementwise interval array. Invariant (not checked on construction): ``lo <= hi``."""

    lo: F64
    hi: F64

    @staticmethod
    def of(lo: ArrayLike, hi: ArrayLike | None = None) -> Interval:
        """An interval from bounds (or a point interval from one array)."""
        lo_a = _f64(lo)
        hi_a = lo_a if hi is None else _f64(hi)
        lo_a, hi_a = np.broadcast_arrays(lo_a, hi_a)
        return Interval(np.array(lo_a), np.array(hi_a))

    @staticmethod
    def point(x: ArrayLike) -> Interval:
        return Interval.of(x)

    @staticmethod
    def exact(value: Fraction | int | float, shape: tuple[int, ...] = ()) -> Interval:
        """The tightest float interval around an exact rational constant."""
        q = Fraction(value)
        try:
            f = float(q)  # correctly rounded
        except OverflowError:  # |q| beyond the largest float: between it and infinity
            big = math.nextafter(INF, 0.0)
            lo, hi = (big, INF) if q > 0 else (-INF, -big)
            return Interval(np.full(shape, lo), np.full(shape, hi))
        lo = f if Fraction(f) <= q else math.nextafter(f, -INF)
        hi = f if Fraction(f) >= q else math.nextafter(f, INF)
        return Interval(np.full(shape, lo), np.full(shape, hi))

    @staticmethod
    def entire(shape: tuple[int, ...] = ()) -> Interval:
        return Interval(np.full(shape, -INF), np.full(shape, INF))

    @property
    def shape(self) -> tuple[int, ...]:
        return self.lo.shape

    @property
    def mid(self) -> F64:
        """A float inside the interval (not necessarily the exact midpoint)."""
        m = 0.5 * self.lo + 0.5 * self.hi
        return np.clip(m, self.lo, self.hi)

    @property
    def width(self) -> F64:
        return self.hi - self.lo

    def contains(self, x: ArrayLike) -> NDArray_bool:
        xa = _f64(x)
        return (self.lo <= xa) & (xa <= self.hi)

    def contains_zero(self) -> NDArray_bool:
        return (self.lo <= 0.0) & (self.hi >= 0.0)

    def is_finite(self) -> NDArray_bool:
        return np.isfinite(self.lo) & np.isfinite(self.hi)

    def __getitem__(self, key: Any) -> Interval:
        return Interval(self.lo[key], self.hi[key])

    def __add__(self, other: Operand) -> Interval:
        return add(self, as_interval(other))

    __radd__ = __add__

    def __sub__(self, other: Operand) -> Interval:
        return sub(self, as_interval(other))

    def __rsub__(self, other: Operand) -> Interval:
        return sub(as_interval(other), self)

    def __mul__(self, other: Operand) -> Interval:
        return mul(self, as_interval(other))

    __rmul__ = __mul__

    def __truediv__(self, other: Operand) -> Interval:
        return div(self, as_interval(other))

    def __rtruediv__(self, other: Operand) -> Interval:
        return div(as_interval(other), self)

    def __neg__(self) -> Interval:
        return Interval(-self.hi, -self.lo)

    def __pow__(self, n: int) -> Interval:
        return pow_int(self, n)


NDArray_bool = np.ndarray  # boolean arrays; numpy's typing of bool arrays is noisy


def as_interval(x: Operand) -> Interval:
    if isinstance(x, Interval):
        return x
    if isinstance(x, int | float):
        return Interval.exact(x)
    raise TypeError(f"cannot use {type(x).__name__} as an interval")


def add(a: Interval, b: Interval) -> Interval:
    lo, hi = sanitize(down(a.lo + b.lo), up(a.hi + b.hi))
    return Interval(lo, hi)


def sub(a: Interval, b: Interval) -> Interval:
    lo, hi = sanitize(down(a.lo - b.hi), up(a.hi - b.lo))
    return Interval(lo, hi)


def mul(a: Interval, b: Interval) -> Interval:
    """``a × b``. A point operand (one array as both bounds, as ``Interval(x, x)`` builds it)
    takes :func:`_mul_point`: the same floats with half the products."""
    if b.lo is b.hi:
        return _mul_point(a, b.lo)
    if a.lo is a.hi:
        return _mul_point(b, a.lo)
    p1 = a.lo * b.lo
    p2 = a.lo * b.hi
    p3 = a.hi * b.lo
    p4 = a.hi * b.hi
    # np.minimum/maximum propagate NaN (0 × inf), which sanitize turns into "unknown".
    lo = down(np.minimum(np.minimum(p1, p2), np.minimum(p3, p4)))
    hi = up(np.maximum(np.maximum(p1, p2), np.maximum(p3, p4)))
    return Interval(*sanitize(lo, hi))


def _mul_point(a: Interval, x: F64) -> Interval:
    """``a × [x, x]``: of the four products two pairs are the same floats (IEEE products
    commute bitwise), so the min and max of the four are those of ``a.lo·x`` and ``a.hi·x``."""
    p_lo = a.lo * x
    p_hi = a.hi * x
    lo = down(np.minimum(p_lo, p_hi))
    hi = up(np.maximum(p_lo, p_hi))
    return Interval(*sanitize(lo, hi))


def div(a: Interval, b: Interval) -> Interval:
    """``a / b``; a divisor that contains 0 gives the entire line (explicitly)."""
    zero_in = (b.lo <= 0.0) & (b.hi >= 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        q1, q2, q3, q4 = a.lo / b.lo, a.lo / b.hi, a.hi / b.lo, a.hi / b.hi
        lo = down(np.minimum(np.minimum(q1, q2), np.minimum(q3, q4)))
        hi = up(np.maximum(np.maximum(q1, q2), np.maximum(q3, q4)))
    lo, hi = sanitize(lo, hi)
    return Interval(np.where(zero_in, -INF, lo), np.where(zero_in, INF, hi))


def square(a: Interval) -> Interval:
    """``a²`` without the dependency problem of ``a × a``."""
    mag_hi = np.maximum(np.abs(a.lo), np.abs(a.hi))
    mag_lo = np.where((a.lo <= 0.0) & (a.hi >= 0.0), 0.0, np.minimum(np.abs(a.lo), np.abs(a.hi)))
    lo = np.maximum(down(mag_lo * mag_lo), 0.0)
    hi = up(mag_hi * mag_hi)
    return Interval(*sanitize(lo, hi))


def _pow_nonneg(x: F64, n: int, step: object) -> F64:
    """``x**n`` for ``x >= 0`` by repeated squaring, each product stepped by ``step``."""
    result = np.ones_like(x)
    base = x.copy()
    first = True
    while n:
        if n & 1:
            result = base.copy() if first else step(result * base)  # type: ignore[operator]
            first = False
        n >>= 1
        if n:
            base = step(base * base)  # type: ignore[operator]
    return result


def pow_int(a: Interval, n: int) -> Interval:
    """``a**n`` for an integer ``n`` (negative powers divide, with the divisor rule)."""
    if n == 0:
        return Interval(np.ones_like(a.lo), np.ones_like(a.hi))
    if n < 0:
        return div(Interval.exact(1, a.shape), pow_int(a, -n))
    if n == 1:
        return a
    if n % 2 == 0:
        s = square(a)
        if n == 2:
            return s
        half = n // 2
        lo = _pow_nonneg(s.lo, half, down)
        hi = _pow_nonneg(s.hi, half, up)
        return Interval(*sanitize(np.maximum(lo, 0.0), hi))
    # odd n: monotone increasing; magnitudes rounded toward the outside of each bound
    lo_mag_dn = _pow_nonneg(np.abs(a.lo), n, down)
    lo_mag_up = _pow_nonneg(np.abs(a.lo), n, up)
    hi_mag_dn = _pow_nonneg(np.abs(a.hi), n, down)
    hi_mag_up = _pow_nonneg(np.abs(a.hi), n, up)
    lo = np.where(a.lo >= 0, lo_mag_dn, -lo_mag_up)
    hi = np.where(a.hi >= 0, hi_mag_up, -hi_mag_dn)
    return Interval(*sanitize(lo, hi))


def intersect(a: Interval, b: Interval) -> Interval:
    """Intersection (may be empty: then ``lo > hi``; callers decide what that means)."""
    return Interval(np.maximum(a.lo, b.lo), np.minimum(a.hi, b.hi))


def hull(a: Interval, b: Interval) -> Interval:
    return Interval(np.minimum(a.lo, b.lo), np.maximum(a.hi, b.hi))
