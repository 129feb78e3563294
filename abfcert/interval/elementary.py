"""Outward-rounded elementary functions on :class:`Interval` arrays.

Each function is the exact range over the input interval, widened for rounding: monotone
functions are evaluated at the endpoints; periodic ones locate their extrema and poles with a
conservative (widened) test, so a borderline case always includes the extremum or the pole.
Library values get ``TRANSCENDENTAL_REL`` slack (see :mod:`abfcert.interval.rounding`).
"""

from __future__ import annotations

import math

import numpy as np

from abfcert.interval.core import Interval, sanitize
from abfcert.interval.rounding import (
    F64,
    HALF_PI_HI,
    INF,
    PI_HI,
    PI_LO,
    TRANSCENDENTAL_REL,
    down,
    up,
    widen_transcendental,
)

_TWO_PI = 2.0 * math.pi
_PERIOD_GUARD_ABS = 1e-9
_PERIOD_GUARD_REL = 1e-13
"""Extra width (in periods) when testing whether an interval contains an extremum or a pole.
The float estimate of ``t = (x − c) / p`` is off by a few ulp of ``t`` (≈ 4.4e-16·|t|) plus
the error of the float phase and period (≈ 1e-16·|t|); the guard is 200× that."""
_PERIODIC_LIMIT = 2.0**40
"""Beyond this magnitude periodic functions return their full range (or the entire line)."""


def _lo_of(f: F64) -> F64:
    return widen_transcendental(f)[0]


def _hi_of(f: F64) -> F64:
    return widen_transcendental(f)[1]


def exp(a: Interval) -> Interval:
    with np.errstate(over="ignore"):
        lo = np.maximum(_lo_of(np.exp(a.lo)), 0.0)
        hi = _hi_of(np.exp(a.hi))
    return Interval(*sanitize(lo, hi))


def sqrt(a: Interval) -> Interval:
    """Square root (correctly rounded); the part of the input below 0 is ignored, and an
    interval entirely below 0 gives the entire line (the side conditions forbid it)."""
    neg = a.hi < 0.0
    with np.errstate(invalid="ignore"):
        lo = np.maximum(down(np.sqrt(np.maximum(a.lo, 0.0))), 0.0)
        hi = up(np.sqrt(np.maximum(a.hi, 0.0)))
    return Interval(np.where(neg, -INF, lo), np.where(neg, INF, hi))


def tanh(a: Interval) -> Interval:
    lo = np.maximum(_lo_of(np.tanh(a.lo)), -1.0)
    hi = np.minimum(_hi_of(np.tanh(a.hi)), 1.0)
    return Interval(lo, hi)


def atan(a: Interval) -> Interval:
    lo = np.maximum(_lo_of(np.arctan(a.lo)), -HALF_PI_HI)
    hi = np.minimum(_hi_of(np.arctan(a.hi)), HALF_PI_HI)
    return Interval(lo, hi)


def _contains_phase(a: Interval, phase: float, period: float) -> np.ndarray:
    """Whether ``[a.lo, a.hi]`` may contain a point ``phase + k·period`` (k integer).

    Conservative: true whenever it might. ``t = (x − phase) / period`` is computed in float,
    then widened by the guard before looking for an integer between the endpoints."""
    t_lo = (a.lo - phase) / period
    t_hi = (a.hi - phase) / period
    t_lo = t_lo - (_PERIOD_GUARD_ABS + _PERIOD_GUARD_REL * np.abs(t_lo))
    t_hi = t_hi + (_PERIOD_GUARD_ABS + _PERIOD_GUARD_REL * np.abs(t_hi))
    return np.floor(t_hi) >= np.ceil(t_lo)


def _periodic_unsafe(a: Interval, period: float) -> np.ndarray:
    big = ~(np.abs(a.lo) < _PERIODIC_LIMIT) | ~(np.abs(a.hi) < _PERIODIC_LIMIT)
    return big | ((a.hi - a.lo) >= period)


def sin(a: Interval) -> Interval:
    return _sin_like(a, np.sin, max_phase=math.pi / 2, min_phase=-math.pi / 2)


def cos(a: Interval) -> Interval:
    return _sin_like(a, np.cos, max_phase=0.0, min_phase=math.pi)


def _sin_like(a: Interval, fn: np.ufunc, *, max_phase: float, min_phase: float) -> Interval:
    with np.errstate(invalid="ignore"):
        f_lo = fn(a.lo)
        f_hi = fn(a.hi)
    lo = np.minimum(_lo_of(f_lo), _lo_of(f_hi))
    hi = np.maximum(_hi_of(f_lo), _hi_of(f_hi))
    has_max = _contains_phase(a, max_phase, _TWO_PI)
    has_min = _contains_phase(a, min_phase, _TWO_PI)
    full = _periodic_unsafe(a, _TWO_PI)
    hi = np.where(has_max | full, 1.0, np.minimum(hi, 1.0))
    lo = np.where(has_min | full, -1.0, np.maximum(lo, -1.0))
    lo, hi = sanitize(lo, hi)
    return Interval(lo, hi)


def tan(a: Interval) -> Interval:
    """Tangent; an interval that may contain a pole ``π/2 + kπ`` gives the entire line."""
    pole = _contains_phase(a, math.pi / 2, math.pi) | _periodic_unsafe(a, math.pi)
    with np.errstate(invalid="ignore"):
        lo = _lo_of(np.tan(a.lo))
        hi = _hi_of(np.tan(a.hi))
    lo = np.where(pole, -INF, lo)
    hi = np.where(pole, INF, hi)
    return Interval(*sanitize(lo, hi))


def atan2(y: Interval, x: Interval) -> Interval:
    """``atan2(y, x)`` over a box.

    A box that touches the origin or the branch cut (x < 0, y = 0) gives ``[−π, π]``;
    otherwise the angle is continuous on the convex box and its extremes lie at corners."""
    cut = (x.lo <= 0.0) & (y.lo <= 0.0) & (y.hi >= 0.0)
    corners = np.stack(
        [
            np.arctan2(y.lo, x.lo),
            np.arctan2(y.lo, x.hi),
            np.arctan2(y.hi, x.lo),
            np.arctan2(y.hi, x.hi),
        ]
    )
    lo = _lo_of(corners.min(axis=0))
    hi = _hi_of(corners.max(axis=0))
    lo = np.where(cut, -PI_HI, np.maximum(lo, -PI_HI))
    hi = np.where(cut, PI_HI, np.minimum(hi, PI_HI))
    return Interval(*sanitize(lo, hi))


def sigmoid(a: Interval) -> Interval:
    """``σ(x) = 1/(1 + e^{−x}) = (1 + tanh(x/2)) / 2``; increasing, in (0, 1)."""
    t = tanh(Interval(a.lo * 0.5, a.hi * 0.5))
    lo = np.maximum(down(0.5 * (1.0 + t.lo)) - 2.0**-52, 0.0)
    hi = np.minimum(up(0.5 * (1.0 + t.hi)) + 2.0**-52, 1.0)
    return Interval(lo, hi)


def softplus(a: Interval) -> Interval:
    """``log(1 + eˣ)``; increasing, above ``max(x, 0)``."""

    def bounds(x: F64) -> tuple[F64, F64]:
        r = np.logaddexp(0.0, x)
        slack = (np.abs(r) + 1.0) * TRANSCENDENTAL_REL
        return down(r - slack), up(r + slack)

    lo = np.maximum(bounds(a.lo)[0], np.maximum(a.lo, 0.0))
    hi = bounds(a.hi)[1]
    return Interval(*sanitize(lo, hi))


def relu(a: Interval) -> Interval:
    return Interval(np.maximum(a.lo, 0.0), np.maximum(a.hi, 0.0))


def abs_(a: Interval) -> Interval:
    hi = np.maximum(np.abs(a.lo), np.abs(a.hi))
    lo = np.where((a.lo <= 0.0) & (a.hi >= 0.0), 0.0, np.minimum(np.abs(a.lo), np.abs(a.hi)))
    return Interval(lo, hi)


def minimum(a: Interval, b: Interval) -> Interval:
    return Interval(np.minimum(a.lo, b.lo), np.minimum(a.hi, b.hi))


def maximum(a: Interval, b: Interval) -> Interval:
    return Interval(np.maximum(a.lo, b.lo), np.maximum(a.hi, b.hi))


def pi(shape: tuple[int, ...] = ()) -> Interval:
    return Interval(np.full(shape, PI_LO), np.full(shape, PI_HI))


def log(a: Interval) -> Interval:
    """Natural logarithm; the part of the input at or below 0 gives −inf."""
    with np.errstate(divide="ignore", invalid="ignore"):
        lo = np.where(a.lo > 0.0, _lo_of(np.log(np.maximum(a.lo, 0.0))), -INF)
        hi = np.where(a.hi > 0.0, _hi_of(np.log(np.maximum(a.hi, 0.0))), -INF)
    neg = a.hi <= 0.0
    return Interval(np.where(neg, -INF, lo), np.where(neg, INF, hi))


__all__ = [
    "abs_",
    "atan",
    "atan2",
    "cos",
    "exp",
    "log",
    "maximum",
    "minimum",
    "pi",
    "relu",
    "sigmoid",
    "sin",
    "softplus",
    "sqrt",
    "tan",
    "tanh",
]
