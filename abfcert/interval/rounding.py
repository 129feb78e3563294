"""Rounding constants and outward steps for round-to-nearest float64.

The checker never changes the FPU rounding mode (numpy has no API for it, BLAS threads do not
inherit it, SIMD transcendentals ignore it). Instead every result computed in round-to-nearest
is widened by a bound on its error:

* IEEE basic operations (+ − × ÷ sqrt) are correctly rounded, so one ``nextafter`` step
  outward encloses the exact result (subnormals included; overflow gives ±inf, which is an
  enclosure of anything).
* Library transcendentals are not correctly rounded. Their documented worst cases are a few
  ulp (glibc ``libm-test-ulps``: ≤ 3 ulp; numpy's SVML-derived SIMD kernels: ≤ 4 ulp). We widen
  by ``TRANSCENDENTAL_REL · |r| + FLOOR``: ``2⁻⁴⁴`` relative is 256 ulp, 64× the 4-ulp figure,
  and ``FLOOR`` absorbs underflow. A regression test compares every function with mpmath.
* Matrix products use a-priori bounds (Higham Thm 3.5): for any summation order, with or
  without FMA, ``|fl(xᵀy) − xᵀy| ≤ γ_n |x|ᵀ|y| + n·η`` with ``γ_n = n u / (1 − n u)``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]

U = 2.0**-53
"""Unit roundoff of binary64, round-to-nearest."""

FLOOR = 2.0**-960
"""Absolute slack that absorbs every underflow term (η = 2⁻¹⁰⁷⁴ per operation, or the
realmin-sized terms of flush-to-zero), with a huge margin for realistic operation counts."""

TRANSCENDENTAL_REL = 2.0**-44
"""Relative slack applied to every library transcendental (256 ulp)."""

INF = math.inf


def gamma(n: int) -> float:
    """``γ_n = n u / (1 − n u)`` rounded upward (needs ``n u < 1``)."""
    if n * U >= 0.5:
        raise ValueError(f"gamma({n}) is not defined for such long sums")
    g = (n * U) / (1.0 - n * U)
    return math.nextafter(g, INF) * (1.0 + 4.0 * U)


_STEP = 2.0**-52
_TINY = 2.0**-1074


def down(x: F64) -> F64:
    """A float at or below the predecessor of ``x`` (elementwise), so it is ≤ the exact value of
    any IEEE operation whose rounded result is ``x``.

    ``x − (|x|·2⁻⁵² + 2⁻¹⁰⁷⁴)``: the subtrahend is at least ulp(x) (for normal and subnormal
    x alike), so the exact difference is ≤ pred(x), and round-to-nearest is monotone, so the
    computed difference is ≤ pred(x) too. Five times faster than ``np.nextafter``; at most one
    extra ulp of width. An infinite ``x`` gives NaN or ±inf, which callers sanitize."""
    step = _step(x)
    if isinstance(step, np.ndarray):  # in place: the same floats, fewer temporaries
        return np.subtract(x, step, out=step)
    return x - step


def up(x: F64) -> F64:
    """A float at or above the successor of ``x`` (see :func:`down`)."""
    step = _step(x)
    if isinstance(step, np.ndarray):
        return np.add(x, step, out=step)
    return x + step


def _step(x: F64) -> F64:
    """``|x|·2⁻⁵² + 2⁻¹⁰⁷⁴``, a new array for an array x."""
    s = np.abs(x)
    if isinstance(s, np.ndarray) and s.dtype == np.float64:
        s *= _STEP
        s += _TINY
        return s
    return s * _STEP + _TINY


def down_scalar(x: float) -> float:
    return math.nextafter(x, -INF)


def up_scalar(x: float) -> float:
    return math.nextafter(x, INF)


def widen_transcendental(r: F64) -> tuple[F64, F64]:
    """Enclose the true value of a library transcendental whose computed value is ``r``."""
    slack = np.abs(r) * TRANSCENDENTAL_REL + FLOOR
    return down(r - slack), up(r + slack)


PI_LO = math.pi
"""math.pi is the binary64 value just below π."""
PI_HI = math.nextafter(math.pi, INF)
HALF_PI_LO = math.pi / 2
HALF_PI_HI = math.nextafter(math.pi / 2, INF)
