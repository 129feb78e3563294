"""High-precision reference values for testing the float64 interval layer.

Three kinds of reference, each an *enclosure* of the exact mathematical value, so a fast
interval that contains the reference also contains the truth:

* **Exact rationals** (:func:`exact_range`, :func:`exact_pow_range`): the basic operations
  ``+ − × ÷`` and integer powers of float64 endpoints are rational, so their exact ranges are
  computed with :class:`fractions.Fraction` (unbounded ends are ``±math.inf``).
* **Interval enclosures** (:func:`ref_interval`, :func:`ref_box`, :func:`iv_eval_sympy`), built
  with a private mpmath ``iv`` context at :data:`REF_PREC` = 113 bits (directed rounding).
  mpmath 1.3's ``iv`` lacks ``atan``, ``tanh``, ``sigmoid`` and ``softplus``, computes
  ``tan`` as ``sin/cos`` and returns an inverted interval from ``atan2`` on boxes that touch
  the negative real axis from below, so every function here is composed from *monotone*
  pieces whose endpoint values ``iv`` encloses, and each non-monotone function adds its
  extrema (or poles) when a high-precision test says the interval may contain one:

  ========== ================================================================================
  exp        ``iv.exp``; arguments beyond ±10⁴ are widened to ±∞ on that side (keeps mpmath
             away from astronomically large exponents; widening keeps an enclosure)
  log, sqrt  ``iv`` on the part of the input inside the domain (``None`` if there is none)
  sin, cos   endpoint values via ``iv.sin``/``iv.cos`` on point intervals; ±1 added when
             ``π/2 + 2kπ`` (sin max) etc. may lie in the interval; ``[−1, 1]`` if ``|x| > 2⁶⁰``
  tan        ``[tan a, tan b]`` from point intervals; the entire line if a pole
             ``π/2 + kπ`` may lie in ``[a, b]`` (or ``|x| > 2⁶⁰``)
  atan       ``iv.atan2(x, 1)`` (``x = 1 > 0``: mpmath's right-half-plane case, increasing in x)
  atan2      ``[−π, π]`` when the box touches the cut ``{x ≤ 0, y = 0}`` (this includes the
             origin); otherwise ``iv.atan2`` (continuous there; its half-plane cases are right)
  tanh       increasing; endpoint values ``1 − 2/(exp(2x) + 1)`` at ``113 + log₂(1/|x|)``
             bits so the cancellation near 0 keeps 113 relative bits; ``|x| < 2⁻⁶⁰⁰``:
             ``tanh x ∈ x·[1 − 2⁻¹⁰⁰⁰, 1]``
  sigmoid    increasing; endpoint values ``1/(1 + exp(−x))``
  softplus   increasing; endpoint values ``log(1 + eˣ)`` for ``−60 < x ≤ 0``,
             ``x + log(1 + e⁻ˣ)`` for ``0 < x < 60``, and
             ``log(1 + u) ∈ [u − u²/2, u − u²/2 + u³/3]`` (``u = e^{−|x|}``) in the tails
  relu, abs, min, max, square, pow_int, + − × ÷   exact endpoint formulas in ``iv``;
             a divisor containing 0 gives the entire line (``None`` if it is exactly 0)
  ========== ================================================================================

  mpmath applies a rounding direction to an *approximation* of the function value (14 to
  30 guard bits; ``atan2`` only about 3), so every library transcendental above is finally
  widened outward by a relative ``2⁻¹⁰⁵`` and clipped to the function's provable range
  (``|sin| ≤ 1``, ``0 ≤ σ ≤ 1``, ``softplus(x) ≥ max(x, 0)``, ...). Sums, products and
  quotients of ``iv`` and ``from_rational`` are correctly rounded and need no margin.

  An undefined operation is handled as the range over the points where it *is* defined
  (``sqrt([−1, 4]) = [0, 2]``); ``None`` means "defined nowhere" and is never compared.
* **Point values** (:func:`ref_point`): mpmath ``mp`` at :data:`POINT_PREC` = 256 bits, for
  error measurements. Containment tests that need rigour use ``ref_interval(f, x, x)``.

Compare fast bounds with :func:`encloses` (exact float-vs-mpf/Fraction comparisons, never a
conversion of a reference back to float).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from fractions import Fraction
from typing import Any

import mpmath
import sympy
from mpmath import libmp
from mpmath.ctx_iv import MPIntervalContext

REF_PREC = 113
"""Bits of the interval reference (binary128's significand)."""

POINT_PREC = 256
"""Bits of the point references."""

_PHASE_PREC = 256
"""Bits used to decide whether an interval contains an extremum or pole; with |x| ≤ 2⁶⁰ the
phase ``x/π`` is known to ≈2⁻¹⁹⁰, far closer than any float comes to ``kπ/2``."""

_PERIODIC_LIMIT = 2.0**60
_EXP_CLAMP = 1e4

IV = MPIntervalContext()
IV.prec = REF_PREC
MP = mpmath.MPContext()
MP.prec = POINT_PREC

IVal = Any
"""An mpmath ``iv`` interval (mpmath ships no type stubs)."""

Ext = Fraction | float
"""An extended real for exact references: a Fraction, or ``±math.inf``."""


class UnsupportedExpression(ValueError):
    """The sympy expression uses something the reference evaluator does not know."""


# --------------------------------------------------------------------------- iv helpers
def iv_of(lo: float | Any, hi: float | Any | None = None) -> IVal:
    """The interval ``[lo, hi]`` (floats convert exactly; ``-0.0`` becomes 0)."""
    return IV.mpf([lo, lo if hi is None else hi])


def _raw(x: IVal) -> tuple[Any, Any]:
    return x._mpi_  # type: ignore[no-any-return]


def _mk(lo_raw: Any, hi_raw: Any) -> IVal:
    return IV.make_mpf((lo_raw, hi_raw))


def _pt(raw: Any, ctx: MPIntervalContext = IV) -> IVal:
    return ctx.make_mpf((raw, raw))


def _lo(x: IVal) -> Any:
    return _raw(x)[0]


def _hi(x: IVal) -> Any:
    return _raw(x)[1]


def _is_inf(raw: Any) -> bool:
    return raw in (libmp.finf, libmp.fninf)


def ends(x: IVal) -> tuple[mpmath.mpf, mpmath.mpf]:
    """The endpoints of an ``iv`` interval as exact ``mp`` numbers."""
    a, b = _raw(x)
    return MP.make_mpf(a), MP.make_mpf(b)


_ENTIRE = (libmp.fninf, libmp.finf)


def _entire() -> IVal:
    return _mk(*_ENTIRE)


def _min_raw(x: Any, y: Any) -> Any:
    return y if libmp.mpf_lt(y, x) else x


def _max_raw(x: Any, y: Any) -> Any:
    return y if libmp.mpf_gt(y, x) else x


def _mag(raw: Any) -> int:
    """An integer ``m`` with ``|x| < 2^m`` (for finite nonzero x)."""
    _sign, man, exp, bc = raw
    return int(exp + bc) if man else -(10**9)


# --------------------------------------------------------------------------- periodic tests
_PI_LO = libmp.mpf_pi(_PHASE_PREC, libmp.round_floor)
_PI_HI = libmp.mpf_pi(_PHASE_PREC, libmp.round_ceiling)


def _over_pi(raw: Any, upward: bool) -> Any:
    """A bound on ``x/π`` (lower, or upper if ``upward``), rounded in that direction."""
    nonneg = not raw[0] or raw == libmp.fzero
    # x ≥ 0: x/π is smallest with the larger π; x < 0: with the smaller π
    divisor = (_PI_LO if nonneg else _PI_HI) if upward else (_PI_HI if nonneg else _PI_LO)
    rnd = libmp.round_ceiling if upward else libmp.round_floor
    return libmp.mpf_div(raw, divisor, _PHASE_PREC, rnd)


def _phase_hit(qa_lo: Any, qb_hi: Any, offset: Fraction, period_in_pi: int) -> bool:
    """Whether ``[qa_lo, qb_hi]`` (bounds on ``x/π``) contains ``offset + k·period_in_pi``
    for an integer k, i.e. ``ceil((qa_lo − offset)/p) ≤ floor((qb_hi − offset)/p)``.
    ``offset`` and ``p`` are dyadic, so the steps below round only when exactness fails."""
    off = libmp.from_rational(offset.numerator, offset.denominator, 64, libmp.round_nearest)
    per = libmp.from_int(period_in_pi)
    t_lo = libmp.mpf_div(
        libmp.mpf_sub(qa_lo, off, _PHASE_PREC, libmp.round_floor),
        per,
        _PHASE_PREC,
        libmp.round_floor,
    )
    t_hi = libmp.mpf_div(
        libmp.mpf_sub(qb_hi, off, _PHASE_PREC, libmp.round_ceiling),
        per,
        _PHASE_PREC,
        libmp.round_ceiling,
    )
    return bool(libmp.to_int(t_lo, libmp.round_ceiling) <= libmp.to_int(t_hi, libmp.round_floor))


def _phase_bounds(x: IVal) -> tuple[Any, Any]:
    a, b = _raw(x)
    return _over_pi(a, upward=False), _over_pi(b, upward=True)


def _periodic_far(x: IVal) -> bool:
    a, b = _raw(x)
    if _is_inf(a) or _is_inf(b):
        return True
    return _mag(a) > 60 or _mag(b) > 60


# --------------------------------------------------------------------------- functions
def _monotone(x: IVal, point: Callable[[Any], tuple[Any, Any]]) -> IVal:
    """An increasing function from enclosures of its values at the two endpoints."""
    a, b = _raw(x)
    if a == b:
        return _mk(*point(a))
    return _mk(point(a)[0], point(b)[1])


_F = libmp.round_floor
_C = libmp.round_ceiling
_P = REF_PREC
_TINY = libmp.from_man_exp(1, -20000)
_ONE_BELOW = libmp.mpf_sub(libmp.fone, _TINY, _P, _F)  # 1 − 2⁻¹¹³, below 1 − 2⁻²⁰⁰⁰⁰
_SHRINK = libmp.mpf_sub(libmp.fone, libmp.from_man_exp(1, -1000), 1100, _F)  # 1 − 2⁻¹⁰⁰⁰
_CLAMP_LO = libmp.from_int(-int(_EXP_CLAMP))
_CLAMP_HI = libmp.from_int(int(_EXP_CLAMP))


_MARGIN_BITS = REF_PREC - 8
"""mpmath applies the requested rounding direction to an *approximation* (``mpf_exp`` has
14 guard bits, ``mpf_log`` 20, ``mpf_atan`` 30, ``mpf_atan2`` only about 3), so a "directed"
result can sit on the wrong side of the true value by a fraction of an ulp at 113 bits.
Every library transcendental is therefore widened outward by ``2⁻¹⁰⁵`` relative, far more
than those errors and still ~10¹⁶ times tighter than the fast layer's slack."""


def _widen(lo: Any, hi: Any) -> tuple[Any, Any]:
    """``[lo − |lo|·2⁻¹⁰⁵, hi + |hi|·2⁻¹⁰⁵]``, rounded outward (infinities and 0 stay)."""
    if not _is_inf(lo):
        lo = libmp.mpf_sub(lo, libmp.mpf_shift(libmp.mpf_abs(lo), -_MARGIN_BITS), _P, _F)
    if not _is_inf(hi):
        hi = libmp.mpf_add(hi, libmp.mpf_shift(libmp.mpf_abs(hi), -_MARGIN_BITS), _P, _C)
    return lo, hi


def _clamp(lo: Any, hi: Any, floor: Any, ceiling: Any) -> tuple[Any, Any]:
    """Intersect with a range the function provably stays in (undoes over-widening)."""
    return _max_raw(lo, floor), _min_raw(hi, ceiling)


def _neg(raw: Any) -> Any:
    return libmp.mpf_neg(raw)


def _is_neg(raw: Any) -> bool:
    return bool(raw[0]) and raw != libmp.fzero


def _exp_point(raw: Any) -> tuple[Any, Any]:
    if libmp.mpf_lt(raw, _CLAMP_LO):
        return libmp.fzero, libmp.mpf_exp(_CLAMP_LO, _P, _C)
    if libmp.mpf_gt(raw, _CLAMP_HI):
        return libmp.mpf_exp(_CLAMP_HI, _P, _F), libmp.finf
    return _clamp(
        *_widen(libmp.mpf_exp(raw, _P, _F), libmp.mpf_exp(raw, _P, _C)), libmp.fzero, libmp.finf
    )


def r_exp(x: IVal) -> IVal:
    return _monotone(x, _exp_point)


def r_log(x: IVal) -> IVal | None:
    a, b = _raw(x)
    if not libmp.mpf_gt(b, libmp.fzero):
        return None
    hi = libmp.mpf_log(b, _P, _C)
    lo = libmp.mpf_log(a, _P, _F) if libmp.mpf_gt(a, libmp.fzero) else libmp.fninf
    return _mk(*_widen(lo, hi))


def r_sqrt(x: IVal) -> IVal | None:
    a, b = _raw(x)
    if libmp.mpf_lt(b, libmp.fzero):
        return None
    a = _max_raw(a, libmp.fzero)
    lo, hi = _widen(libmp.mpf_sqrt(a, _P, _F), libmp.mpf_sqrt(b, _P, _C))
    return _mk(_max_raw(lo, libmp.fzero), hi)


def _point_mpi(
    fn: Callable[[tuple[Any, Any], int], tuple[Any, Any]], bounded: bool
) -> Callable[[IVal], IVal]:
    def value(p: IVal) -> IVal:
        lo, hi = _widen(*fn(_raw(p), _P))
        return _mk(*(_clamp(lo, hi, libmp.fnone, libmp.fone) if bounded else (lo, hi)))

    return value


_SIN = _point_mpi(libmp.mpi_sin, bounded=True)
_COS = _point_mpi(libmp.mpi_cos, bounded=True)
_TAN = _point_mpi(libmp.mpi_tan, bounded=False)


def _sin_cos(x: IVal, fn: Callable[[IVal], IVal], max_at: Fraction, min_at: Fraction) -> IVal:
    """Endpoint values, widened to ±1 when a maximum ``(max_at + 2k)π`` or a minimum
    ``(min_at + 2k)π`` may lie in the interval."""
    if _periodic_far(x):
        return _mk(libmp.fnone, libmp.fone)
    a, b = _raw(x)
    if a == b:  # a point: its value (a nonzero float is never exactly kπ/2)
        return fn(_pt(a))
    fa, fb = fn(_pt(a)), fn(_pt(b))
    lo = _min_raw(_lo(fa), _lo(fb))
    hi = _max_raw(_hi(fa), _hi(fb))
    qa, qb = _phase_bounds(x)
    if _phase_hit(qa, qb, max_at, 2):
        hi = libmp.fone
    if _phase_hit(qa, qb, min_at, 2):
        lo = libmp.fnone
    return _mk(lo, hi)


def r_sin(x: IVal) -> IVal:
    return _sin_cos(x, _SIN, Fraction(1, 2), Fraction(-1, 2))


def r_cos(x: IVal) -> IVal:
    return _sin_cos(x, _COS, Fraction(0), Fraction(1))


def r_tan(x: IVal) -> IVal:
    if _periodic_far(x) or _phase_hit(*_phase_bounds(x), Fraction(1, 2), 1):
        return _entire()
    return _monotone(x, lambda r: _raw(_TAN(_pt(r))))


def _atan_point(raw: Any) -> tuple[Any, Any]:
    return _widen(libmp.mpf_atan(raw, _P, _F), libmp.mpf_atan(raw, _P, _C))


def r_atan(x: IVal) -> IVal:
    return _monotone(x, _atan_point)


def r_atan2(y: IVal, x: IVal) -> IVal:
    ya, yb = ends(y)
    xa, _xb = ends(x)
    if xa <= 0 and ya <= 0 <= yb:
        return _mk(_lo(-IV.pi), _hi(IV.pi))
    return _mk(*_widen(*_raw(IV.atan2(y, x))))


def _tanh_point(raw: Any) -> tuple[Any, Any]:
    """An enclosure of ``tanh`` at one exact number: ``1 − 2/(e^{2x} + 1)``, increasing in
    ``e^{2x}``, evaluated twice with every rounding directed towards the wanted side."""
    if raw in (libmp.finf, libmp.fninf, libmp.fzero):
        one = libmp.fnone if raw == libmp.fninf else libmp.fone
        return (raw, raw) if raw == libmp.fzero else (one, one)
    m = _mag(raw)
    if m < -600:
        # tanh x = x(1 − δ), 0 ≤ δ < x²/3 < 2⁻¹⁰⁰⁰: between x and x(1 − 2⁻¹⁰⁰⁰)
        if _is_neg(raw):
            return raw, libmp.mpf_mul(raw, _SHRINK, _P, _C)
        return libmp.mpf_mul(raw, _SHRINK, _P, _F), raw
    if m > 15:
        # |x| ≥ 2¹⁵: 1 − |tanh x| < 2e^{−2¹⁶}
        if _is_neg(raw):
            return libmp.fnone, _neg(_ONE_BELOW)
        return _ONE_BELOW, libmp.fone
    # the formula cancels about log₂(1/|x|) bits near 0: pay them in working precision
    wp = _P + max(0, -m) + 24
    two_x = libmp.mpf_shift(raw, 1)

    def bound(lower: bool) -> Any:
        r1, r2 = (_F, _C) if lower else (_C, _F)
        e = libmp.mpf_exp(two_x, wp, r1)
        d = libmp.mpf_add(e, libmp.fone, wp, r1)
        q = libmp.mpf_div(libmp.from_int(2), d, wp, r2)
        return libmp.mpf_sub(libmp.fone, q, wp, r1)

    return _clamp(*_widen(bound(True), bound(False)), libmp.fnone, libmp.fone)


def r_tanh(x: IVal) -> IVal:
    return _monotone(x, _tanh_point)


def _sigmoid_point(raw: Any) -> tuple[Any, Any]:
    """``1/(1 + e^{−x})`` with directed roundings."""
    if raw == libmp.finf:
        return libmp.fone, libmp.fone
    if raw == libmp.fninf:
        return libmp.fzero, libmp.fzero
    if _mag(raw) > 15:
        return (libmp.fzero, _TINY) if _is_neg(raw) else (_ONE_BELOW, libmp.fone)
    wp = _P + 24
    neg_x = _neg(raw)

    def bound(lower: bool) -> Any:
        r1, r2 = (_C, _F) if lower else (_F, _C)
        d = libmp.mpf_add(libmp.fone, libmp.mpf_exp(neg_x, wp, r1), wp, r1)
        return libmp.mpf_div(libmp.fone, d, _P, r2)

    return _clamp(*_widen(bound(True), bound(False)), libmp.fzero, libmp.fone)


def r_sigmoid(x: IVal) -> IVal:
    return _monotone(x, _sigmoid_point)


def _log1p_exp_neg(a: Any, lower: bool) -> Any:
    """A bound on ``log(1 + e^{−a})`` for ``a ≥ 0`` (directed)."""
    r = _F if lower else _C
    if libmp.mpf_ge(a, libmp.from_int(60)):
        # u = e^{−a} < 2⁻⁸⁶: u − u²/2 ≤ log(1 + u) ≤ u − u²/2 + u³/3, both sides increasing in u
        wp = _P + 24
        u = libmp.mpf_exp(_neg(a), wp, r)
        r_sq = _C if lower else _F  # the subtracted term rounds against the bound
        half_sq = libmp.mpf_shift(libmp.mpf_mul(u, u, wp, r_sq), -1)
        g = libmp.mpf_sub(u, half_sq, wp, r)
        if lower:
            return _max_raw(g, libmp.fzero)
        cube = libmp.mpf_div(
            libmp.mpf_mul(libmp.mpf_mul(u, u, wp, _C), u, wp, _C), libmp.from_int(3), wp, _C
        )
        return libmp.mpf_add(g, cube, wp, _C)
    # 1 + u loses the bits of u below 2⁻ʷᵖ; u ≥ 2⁻⁸⁷ here, so 120 extra bits keep 113
    wp = _P + 120
    u = libmp.mpf_exp(_neg(a), wp, r)
    return libmp.mpf_log(libmp.mpf_add(libmp.fone, u, wp, r), wp, r)


def _softplus_point(raw: Any) -> tuple[Any, Any]:
    """``log(1 + eˣ) = max(x, 0) + log(1 + e^{−|x|})`` with directed roundings."""
    if raw == libmp.fninf:
        return libmp.fzero, libmp.fzero
    if raw == libmp.finf:
        return libmp.finf, libmp.finf
    if _mag(raw) > 15:
        if _is_neg(raw):
            return libmp.fzero, _TINY
        return raw, libmp.mpf_add(raw, _TINY, _P, _C)
    a = libmp.mpf_abs(raw)
    lo, hi = _widen(_log1p_exp_neg(a, True), _log1p_exp_neg(a, False))
    if not _is_neg(raw):
        lo, hi = libmp.mpf_add(raw, lo, _P, _F), libmp.mpf_add(raw, hi, _P, _C)
    # softplus(x) > max(x, 0): the widening must not push the lower bound below that
    return _max_raw(lo, _max_raw(raw, libmp.fzero)), hi


def r_softplus(x: IVal) -> IVal:
    return _monotone(x, _softplus_point)


def r_relu(x: IVal) -> IVal:
    a, b = _raw(x)
    return _mk(_max_raw(a, libmp.fzero), _max_raw(b, libmp.fzero))


def r_abs(x: IVal) -> IVal:
    return abs(x)


def r_min(x: IVal, y: IVal) -> IVal:
    return _mk(_min_raw(_lo(x), _lo(y)), _min_raw(_hi(x), _hi(y)))


def r_max(x: IVal, y: IVal) -> IVal:
    return _mk(_max_raw(_lo(x), _lo(y)), _max_raw(_hi(x), _hi(y)))


def r_div(x: IVal, y: IVal) -> IVal | None:
    ya, yb = ends(y)
    if ya == 0 and yb == 0:
        return None
    if ya <= 0 <= yb:
        return _entire()
    return x / y


def r_pow_int(x: IVal, n: int) -> IVal | None:
    if n == 0:
        return IV.mpf(1)
    if n < 0:
        return r_div(IV.mpf(1), x ** (-n))
    return x**n


def r_square(x: IVal) -> IVal:
    return x**2


UNARY: dict[str, Callable[[IVal], IVal | None]] = {
    "exp": r_exp,
    "log": r_log,
    "sqrt": r_sqrt,
    "sin": r_sin,
    "cos": r_cos,
    "tan": r_tan,
    "atan": r_atan,
    "tanh": r_tanh,
    "sigmoid": r_sigmoid,
    "softplus": r_softplus,
    "relu": r_relu,
    "abs": r_abs,
    "square": r_square,
}

BINARY: dict[str, Callable[[IVal, IVal], IVal | None]] = {
    "atan2": r_atan2,
    "min": r_min,
    "max": r_max,
    "add": lambda a, b: a + b,
    "sub": lambda a, b: a - b,
    "mul": lambda a, b: a * b,
    "div": r_div,
}


def ref_box(fn_name: str, *args: tuple[float, float]) -> tuple[mpmath.mpf, mpmath.mpf] | None:
    """An enclosure of ``{fn(x…) : x ∈ box}`` as exact ``mp`` endpoints (None: defined nowhere).

    ``fn_name`` is a key of :data:`UNARY` or :data:`BINARY` (``atan2`` takes ``(y, x)``)."""
    ivs = [iv_of(lo, hi) for lo, hi in args]
    r = UNARY[fn_name](ivs[0]) if len(ivs) == 1 else BINARY[fn_name](*ivs)
    return None if r is None else ends(r)


def ref_interval(fn_name: str, lo: float, hi: float) -> tuple[mpmath.mpf, mpmath.mpf] | None:
    """An enclosure of the range of a unary function over ``[lo, hi]``."""
    return ref_box(fn_name, (lo, hi))


def ref_pow_int(lo: float, hi: float, n: int) -> tuple[mpmath.mpf, mpmath.mpf] | None:
    r = r_pow_int(iv_of(lo, hi), n)
    return None if r is None else ends(r)


# --------------------------------------------------------------------------- point values
def _mp_softplus(x: mpmath.mpf) -> mpmath.mpf:
    return MP.log1p(MP.exp(x)) if x <= 0 else x + MP.log1p(MP.exp(-x))


_POINT: dict[str, Callable[..., mpmath.mpf | None]] = {
    "exp": lambda x: MP.exp(x),
    "log": lambda x: MP.log(x) if x > 0 else None,
    "sqrt": lambda x: MP.sqrt(x) if x >= 0 else None,
    "sin": lambda x: MP.sin(x),
    "cos": lambda x: MP.cos(x),
    "tan": lambda x: MP.tan(x),
    "atan": lambda x: MP.atan(x),
    "atan2": lambda y, x: MP.atan2(y, x),
    "tanh": lambda x: MP.tanh(x),
    "sigmoid": lambda x: 1 / (1 + MP.exp(-x)),
    "softplus": _mp_softplus,
    "logaddexp": lambda a, b: max(a, b) + MP.log1p(MP.exp(-abs(a - b))),
    "relu": lambda x: max(x, MP.zero),
    "abs": lambda x: abs(x),
    "square": lambda x: x * x,
    "pow_int": lambda x, n: x**n if (n >= 0 or x != 0) else None,
}


def ref_point(fn_name: str, *args: float | int) -> mpmath.mpf | None:
    """``fn(args)`` in mpmath at :data:`POINT_PREC` bits (None where undefined).

    Accurate to a few units in the 256th bit; for error measurements, not for proofs."""
    if fn_name == "pow_int":
        x, n = args
        return _POINT[fn_name](MP.mpf(x), int(n))
    return _POINT[fn_name](*(MP.mpf(a) for a in args))


# --------------------------------------------------------------------------- exact arithmetic
def exact(x: float) -> Ext:
    """A float as an exact extended real (``-0.0`` is 0)."""
    return x if math.isinf(x) else Fraction(x)


def _div_by_positive_part(al: Fraction, ah: Fraction, t_hi: Fraction) -> tuple[Ext, Ext]:
    """Range of ``s/t`` over ``s ∈ [al, ah]`` and ``t ∈ (0, t_hi]``."""
    if al == 0 and ah == 0:
        return Fraction(0), Fraction(0)
    if al >= 0:
        return al / t_hi, math.inf
    if ah <= 0:
        return -math.inf, ah / t_hi
    return -math.inf, math.inf


def _div_range(al: Fraction, ah: Fraction, bl: Fraction, bh: Fraction) -> tuple[Ext, Ext] | None:
    """Range of ``s/t`` over ``s ∈ [al, ah]``, ``t ∈ [bl, bh] ∖ {0}``: the hull of the images
    of the divisor's negative and positive parts (unbounded when the divisor reaches 0)."""
    if bl > 0 or bh < 0:
        qs = (al / bl, al / bh, ah / bl, ah / bh)
        return min(qs), max(qs)
    parts: list[tuple[Ext, Ext]] = []
    if bh > 0:
        parts.append(_div_by_positive_part(al, ah, bh))
    if bl < 0:
        lo, hi = _div_by_positive_part(al, ah, -bl)
        parts.append((-hi, -lo))
    if not parts:
        return None
    return min(p[0] for p in parts), max(p[1] for p in parts)


def exact_range(op: str, a: tuple[float, float], b: tuple[float, float]) -> tuple[Ext, Ext] | None:
    """The exact range of ``a op b`` (op: add sub mul div min max) for finite float intervals;
    None when it is defined nowhere (division by exactly 0)."""
    al, ah = Fraction(a[0]), Fraction(a[1])
    bl, bh = Fraction(b[0]), Fraction(b[1])
    if op == "add":
        return al + bl, ah + bh
    if op == "sub":
        return al - bh, ah - bl
    if op == "mul":
        ps = (al * bl, al * bh, ah * bl, ah * bh)
        return min(ps), max(ps)
    if op == "min":
        return min(al, bl), min(ah, bh)
    if op == "max":
        return max(al, bl), max(ah, bh)
    if op == "div":
        return _div_range(al, ah, bl, bh)
    raise KeyError(op)


def exact_pow_range(a: tuple[float, float], n: int) -> tuple[Ext, Ext] | None:
    """The exact range of ``x**n`` over a finite float interval (``x⁰ = 1``; a negative power
    ranges over ``x ≠ 0``)."""
    lo, hi = Fraction(a[0]), Fraction(a[1])
    if n == 0:
        return Fraction(1), Fraction(1)
    if n < 0:
        p_lo, p_hi = exact_pow_range(a, -n)  # type: ignore[misc]
        assert isinstance(p_lo, Fraction) and isinstance(p_hi, Fraction)
        return _div_range(Fraction(1), Fraction(1), p_lo, p_hi)
    if n % 2 == 1:
        return lo**n, hi**n
    e_lo, e_hi = lo**n, hi**n
    return (Fraction(0) if lo <= 0 <= hi else min(e_lo, e_hi)), max(e_lo, e_hi)


# --------------------------------------------------------------------------- comparisons
def encloses(fast_lo: float, fast_hi: float, ref: tuple[Any, Any] | None) -> bool:
    """Whether the float interval ``[fast_lo, fast_hi]`` contains the reference set.

    ``ref`` holds ``mp`` numbers or extended rationals (None: the empty set). Comparisons are
    exact: Python compares floats with Fractions exactly and mpmath converts floats exactly.
    A NaN bound never encloses anything."""
    if math.isnan(fast_lo) or math.isnan(fast_hi):
        return False
    if ref is None:
        return True
    r_lo, r_hi = ref
    return bool(fast_lo <= r_lo) and bool(r_hi <= fast_hi)


# --------------------------------------------------------------------------- sympy trees
_SYMPY_UNARY: dict[type, Callable[[IVal], IVal | None]] = {
    sympy.sin: r_sin,
    sympy.cos: r_cos,
    sympy.tan: r_tan,
    sympy.atan: r_atan,
    sympy.exp: r_exp,
    sympy.log: r_log,
    sympy.tanh: r_tanh,
    sympy.Abs: r_abs,
}


def _iv_rational(p: int, q: int) -> IVal:
    """``p/q`` rounded down and up at 113 bits from the exact quotient (converting ``p`` and
    ``q`` first would round each of them and could loosen the enclosure)."""
    return _mk(libmp.from_rational(p, q, _P, _F), libmp.from_rational(p, q, _P, _C))


def iv_eval_sympy(
    expr: sympy.Basic, box: Mapping[sympy.Symbol, tuple[float, float]]
) -> IVal | None:
    """Enclose the range of a sympy expression over a box, walking the tree in mpmath ``iv``.

    Shared subtrees are evaluated once. Numbers are exact: a sympy ``Float`` means its exact
    binary value (as the compiler reads it). Returns ``None`` when some operation is defined
    nowhere on the box (e.g. ``sqrt`` of a negative interval, division by exactly 0)."""
    env = {s: iv_of(lo, hi) for s, (lo, hi) in box.items()}
    memo: dict[sympy.Basic, IVal | None] = {}

    def ev(e: sympy.Basic) -> IVal | None:
        if e in memo:
            return memo[e]
        r = _ev(e)
        memo[e] = r
        return r

    def all_of(es: tuple[sympy.Basic, ...]) -> list[IVal] | None:
        vals = [ev(a) for a in es]
        return None if any(v is None for v in vals) else vals

    def _ev(e: sympy.Basic) -> IVal | None:
        if isinstance(e, sympy.Symbol):
            if e not in env:
                raise UnsupportedExpression(f"unknown symbol {e}")
            return env[e]
        if e is sympy.pi:
            return IV.pi
        if e is sympy.E:
            return r_exp(IV.mpf(1))
        if isinstance(e, sympy.Rational):
            return _iv_rational(int(e.p), int(e.q))
        if isinstance(e, sympy.Float):
            q = sympy.Rational(e)
            return _iv_rational(int(q.p), int(q.q))
        if isinstance(e, sympy.Add | sympy.Mul):
            vals = all_of(e.args)
            if vals is None:
                return None
            acc = vals[0]
            for v in vals[1:]:
                acc = acc + v if isinstance(e, sympy.Add) else acc * v
            return acc
        if isinstance(e, sympy.Pow):
            return _ev_pow(e)
        if isinstance(e, sympy.atan2):
            vals = all_of(e.args)
            return None if vals is None else r_atan2(vals[0], vals[1])
        if isinstance(e, sympy.Min | sympy.Max):
            vals = all_of(e.args)
            if vals is None:
                return None
            f = r_min if isinstance(e, sympy.Min) else r_max
            acc = vals[0]
            for v in vals[1:]:
                acc = f(acc, v)
            return acc
        for cls, fn in _SYMPY_UNARY.items():
            if isinstance(e, cls):
                (arg,) = e.args  # type: ignore[attr-defined]
                v = ev(arg)
                return None if v is None else fn(v)
        raise UnsupportedExpression(f"{type(e).__name__} in {e}")

    def _ev_pow(e: sympy.Pow) -> IVal | None:
        base_e, exp_e = e.args
        b = ev(base_e)
        if b is None:
            return None
        if exp_e.is_Integer:
            return r_pow_int(b, int(exp_e))
        if exp_e == sympy.Rational(1, 2):
            return r_sqrt(b)
        if exp_e == sympy.Rational(-1, 2):
            s = r_sqrt(b)
            return None if s is None else r_div(IV.mpf(1), s)
        if isinstance(exp_e, sympy.Rational):
            lg = r_log(b)
            if lg is None:
                return None
            return r_exp(_iv_rational(int(exp_e.p), int(exp_e.q)) * lg)
        raise UnsupportedExpression(f"exponent {exp_e} in {e}")

    return ev(expr)


# --------------------------------------------------------------------------- networks
# References for the network bounds (abfcert.interval.{affine,mlp,taylor,crown}). They work
# on raw mpmath numbers (``libmp`` tuples), not ``iv`` objects, because that is ~20× faster
# and lets the tests afford a few hundred cells: a float64 weight times a 113-bit endpoint
# is exact, sums are exact, and each layer's results are rounded outward to REF_PREC bits
# once. Only the activations' endpoint values round (directed, widened: ``_tanh_point`` and
# friends above). The structure is the fast code's IBP: the exact range of ``W h + b`` over
# the box of ``h``, then the exact range of the activation over each pre-activation interval.

RawIv = tuple[Any, Any]
"""An interval of raw mpf endpoints ``(lo, hi)``, lo ≤ hi."""

_IV_HI = MPIntervalContext()
_IV_HI.prec = 256


def raw(x: float) -> Any:
    """A float as an exact raw mpf."""
    return libmp.from_float(float(x))


def raw_point(x: float) -> RawIv:
    r = raw(x)
    return r, r


def _round_out(iv: RawIv) -> RawIv:
    return libmp.mpf_pos(iv[0], _P, _F), libmp.mpf_pos(iv[1], _P, _C)


def _iv_hi_raw(x: IVal) -> RawIv:
    return _raw(x)


def _raw_mul_iv(a: RawIv, b: RawIv) -> RawIv:
    """The exact range of ``a·b`` (4 exact products)."""
    ps = [libmp.mpf_mul(x, y) for x in a for y in b]
    lo, hi = ps[0], ps[0]
    for p in ps[1:]:
        lo, hi = _min_raw(lo, p), _max_raw(hi, p)
    return lo, hi


def _scaled(w: Any, w_neg: bool, iv: RawIv) -> RawIv:
    """The exact range of ``w·x`` for a point ``w`` and ``x`` in ``iv``."""
    a, b = libmp.mpf_mul(w, iv[0]), libmp.mpf_mul(w, iv[1])
    return (b, a) if w_neg else (a, b)


def ref_affine(
    weight: Any, bias: Any | None, box: list[RawIv], rel_uncertainty: float = 0.0
) -> list[RawIv]:
    """An enclosure of ``{W* h + b : h ∈ box, |W* − W| ≤ ρ|W|}`` per output (ρ =
    ``rel_uncertainty``, a float taken exactly): exact sums of the per-term extremes, then
    rounded outward. ``weight`` is a float array (m, n), ``bias`` (m,) or None."""
    m, n = weight.shape
    rho = raw(rel_uncertainty)
    out = []
    for i in range(m):
        lo = hi = raw(bias[i]) if bias is not None else libmp.fzero
        for j in range(n):
            w = float(weight[i, j])
            if w == 0.0:
                continue
            wr = raw(w)
            if rel_uncertainty == 0.0:
                t_lo, t_hi = _scaled(wr, w < 0.0, box[j])
            else:
                dw = libmp.mpf_mul(libmp.mpf_abs(wr), rho)
                t_lo, t_hi = _raw_mul_iv((libmp.mpf_sub(wr, dw), libmp.mpf_add(wr, dw)), box[j])
            lo, hi = libmp.mpf_add(lo, t_lo), libmp.mpf_add(hi, t_hi)
        out.append(_round_out((lo, hi)))
    return out


# Activation ranges. Each function of z is written through a monotone quantity v(z) (t = tanh z,
# s = σ(z), or z itself) and a polynomial P(v) whose critical points are known in closed form,
# so the exact range over [v_lo, v_hi] is the hull of P at both ends and at the critical points
# that may lie inside (enclosed at 256 bits: including one that is just outside only widens).
_Crit = tuple[Any, Any, Any, Any]
"""(abscissa lo, abscissa hi, value lo, value hi), raw."""


def _crit(abscissa: IVal, value: IVal) -> _Crit:
    return (*_iv_hi_raw(abscissa), *_iv_hi_raw(value))


_S3 = _IV_HI.sqrt(3)
_S23 = _IV_HI.sqrt(_IV_HI.mpf(2) / 3)
_ACT_POLY: dict[tuple[str, int], tuple[tuple[int, ...], tuple[_Crit, ...]]] = {
    # tanh, in t: σ′ = 1 − t², σ″ = −2t + 2t³, σ‴ = −2 + 8t² − 6t⁴
    ("tanh", 1): ((1, 0, -1), (_crit(_IV_HI.mpf(0), _IV_HI.mpf(1)),)),
    ("tanh", 2): (
        (0, -2, 0, 2),
        (_crit(1 / _S3, -4 * _S3 / 9), _crit(-1 / _S3, 4 * _S3 / 9)),
    ),
    ("tanh", 3): (
        (-2, 0, 8, 0, -6),
        (
            _crit(_IV_HI.mpf(0), _IV_HI.mpf(-2)),
            _crit(_S23, _IV_HI.mpf(2) / 3),
            _crit(-_S23, _IV_HI.mpf(2) / 3),
        ),
    ),
    # sigmoid, in s: σ′ = s − s², σ″ = s − 3s² + 2s³, σ‴ = s − 7s² + 12s³ − 6s⁴
    ("sigmoid", 1): ((0, 1, -1), (_crit(_IV_HI.mpf(0.5), _IV_HI.mpf(0.25)),)),
    ("sigmoid", 2): (
        (0, 1, -3, 2),
        (_crit((3 - _S3) / 6, _S3 / 18), _crit((3 + _S3) / 6, -_S3 / 18)),
    ),
    ("sigmoid", 3): (
        (0, 1, -7, 12, -6),
        (
            _crit(_IV_HI.mpf(0.5), _IV_HI.mpf(-0.125)),
            _crit((1 - _S23) / 2, _IV_HI.mpf(1) / 24),
            _crit((1 + _S23) / 2, _IV_HI.mpf(1) / 24),
        ),
    ),
}
_ACT_POLY[("softplus", 1)] = ((0, 1), ())
_ACT_POLY[("softplus", 2)] = _ACT_POLY[("sigmoid", 1)]
_ACT_POLY[("softplus", 3)] = _ACT_POLY[("sigmoid", 2)]


def _poly(coefs: tuple[int, ...], v: Any) -> Any:
    """``Σ cₖ vᵏ`` exactly (Horner)."""
    acc = libmp.from_int(coefs[-1])
    for c in reversed(coefs[:-1]):
        acc = libmp.mpf_add(libmp.mpf_mul(acc, v), libmp.from_int(c))
    return acc


def _poly_range(coefs: tuple[int, ...], crits: tuple[_Crit, ...], v: RawIv) -> RawIv:
    a, b = _poly(coefs, v[0]), _poly(coefs, v[1])
    lo, hi = _min_raw(a, b), _max_raw(a, b)
    for c_lo, c_hi, val_lo, val_hi in crits:
        if libmp.mpf_le(v[0], c_hi) and libmp.mpf_le(c_lo, v[1]):
            lo, hi = _min_raw(lo, val_lo), _max_raw(hi, val_hi)
    return _round_out((lo, hi))


# memoised: value, σ′ and σ″ at one point share the same endpoint enclosure
_TANH_C = functools.lru_cache(maxsize=1 << 16)(_tanh_point)
_SIGMOID_C = functools.lru_cache(maxsize=1 << 16)(_sigmoid_point)
_SOFTPLUS_C = functools.lru_cache(maxsize=1 << 16)(_softplus_point)

_MONOTONE_POINT: dict[str, Callable[[Any], tuple[Any, Any]]] = {
    "tanh": _TANH_C,
    "sigmoid": _SIGMOID_C,
    "softplus": _SIGMOID_C,  # the variable of softplus′, ″, ‴ is s = σ(z)
}


def _monotone_raw(point: Callable[[Any], tuple[Any, Any]], z: RawIv) -> RawIv:
    if z[0] == z[1]:
        return point(z[0])
    return point(z[0])[0], point(z[1])[1]


def ref_activation(name: str, z: RawIv) -> RawIv:
    """An enclosure of ``{σ(x) : x ∈ z}``."""
    lo, hi = z
    if name == "identity":
        return z
    if name == "relu":
        return _max_raw(lo, libmp.fzero), _max_raw(hi, libmp.fzero)
    if name in ("square", "abs"):
        a, b = libmp.mpf_abs(lo), libmp.mpf_abs(hi)
        small = libmp.fzero if _is_neg(lo) and not _is_neg(hi) else _min_raw(a, b)
        big = _max_raw(a, b)
        if name == "abs":
            return small, big
        return _round_out((libmp.mpf_mul(small, small), libmp.mpf_mul(big, big)))
    point = {"tanh": _TANH_C, "sigmoid": _SIGMOID_C, "softplus": _SOFTPLUS_C}[name]
    return _monotone_raw(point, z)


def ref_activation_derivative(name: str, order: int, z: RawIv) -> RawIv:
    """An enclosure of ``{σ⁽ᵒʳᵈᵉʳ⁾(x) : x ∈ z}`` (order 1, 2, 3). For relu and abs (order
    1) at their kink this is the subdifferential: relu′ ∈ [0, 1], abs′ ∈ [−1, 1] on
    intervals that reach 0."""
    lo, hi = z
    zero, one = libmp.fzero, libmp.fone
    if name == "identity":
        return (one, one) if order == 1 else (zero, zero)
    if name == "square":
        if order == 1:
            return libmp.mpf_shift(lo, 1), libmp.mpf_shift(hi, 1)
        two = libmp.from_int(2)
        return (two, two) if order == 2 else (zero, zero)
    if name == "relu":
        return (one if libmp.mpf_gt(lo, zero) else zero, zero if libmp.mpf_lt(hi, zero) else one)
    if name == "abs":
        return (
            one if libmp.mpf_gt(lo, zero) else libmp.fnone,
            libmp.fnone if libmp.mpf_lt(hi, zero) else one,
        )
    coefs, crits = _ACT_POLY[(name, order)]
    return _poly_range(coefs, crits, _monotone_raw(_MONOTONE_POINT[name], z))


Layer = tuple[Any, Any, str]
"""``(W, b, activation)`` as given to ``abfcert.interval.mlp.build_network``."""


def ref_forward(layers: list[Layer], box: list[RawIv]) -> tuple[list[list[RawIv]], list[RawIv]]:
    """IBP in the reference arithmetic: (pre-activation enclosures per layer, output)."""
    pre = []
    h = box
    for w, b, act in layers:
        z = ref_affine(w, b, h)
        pre.append(z)
        h = [ref_activation(act, zi) for zi in z]
    return pre, h


def ref_jacobian(layers: list[Layer], pre: list[list[RawIv]]) -> list[list[RawIv]]:
    """Forward-mode IBP Jacobian (out × in) from :func:`ref_forward`'s pre-activations:
    ``J_{z₁} = W₁``, ``J_{h_l} = σ′(Z_l) ⊙ J_{z_l}``, ``J_{z_{l+1}} = W_{l+1} J_{h_l}``."""
    w1 = layers[0][0]
    jac = [[raw_point(float(w1[j, i])) for i in range(w1.shape[1])] for j in range(w1.shape[0])]
    for li, (w, _b, act) in enumerate(layers):
        if li > 0:
            n_in = len(jac[0])
            cols = [ref_affine(w, None, [row[i] for row in jac]) for i in range(n_in)]
            jac = [[cols[i][k] for i in range(n_in)] for k in range(w.shape[0])]
        d = [ref_activation_derivative(act, 1, zj) for zj in pre[li]]
        jac = [[_raw_mul_iv(d[j], e) for e in row] for j, row in enumerate(jac)]
    return [[_round_out(e) for e in row] for row in jac]


def encloses_raw(fast_lo: float, fast_hi: float, ref: RawIv) -> bool:
    """Whether ``[fast_lo, fast_hi]`` contains the raw interval (exact; NaN never does)."""
    if math.isnan(fast_lo) or math.isnan(fast_hi):
        return False
    return bool(libmp.mpf_le(raw(fast_lo), ref[0]) and libmp.mpf_le(ref[1], raw(fast_hi)))


def raw_str(iv: RawIv) -> str:
    return f"[{libmp.to_str(iv[0], 20)}, {libmp.to_str(iv[1], 20)}]"


def _mag_raw(iv: RawIv) -> Any:
    return _max_raw(libmp.mpf_abs(iv[0]), libmp.mpf_abs(iv[1]))


def _dot_point_iv(ws: list[Any], ivs: list[RawIv]) -> RawIv:
    """The exact range of ``Σ wⱼ xⱼ`` for points ``wⱼ`` (raw) and intervals ``xⱼ``."""
    lo = hi = libmp.fzero
    for w, iv in zip(ws, ivs, strict=True):
        a, b = _scaled(w, _is_neg(w), iv)
        lo, hi = libmp.mpf_add(lo, a), libmp.mpf_add(hi, b)
    return lo, hi


def ref_taylor(layers: list[Layer], lo: Any, hi: Any, centre: Any) -> tuple[list[RawIv], RawIv]:
    """The Taylor-1 gradient and mean-value value of ``abfcert.interval.taylor`` in exact
    arithmetic, for a one-hidden-layer scalar network, the box ``[lo, hi]`` and the same
    float ``centre`` c (with the exact radius ``r = max(c − lo, hi − c)``):

        ∇B ∈ ∇B(c) ± |H(c)| r + Σⱼ Mⱼ ½ [min(σ‴(Zⱼ), 0), max(σ‴(Zⱼ), 0)] ρⱼ²,
        B ∈ B(c) ± Σₖ mag(Gₖ) rₖ,

    ``Mⱼᵢ = W2ⱼ W1ⱼᵢ``, ``H(c)ᵢₖ = Σⱼ σ″(zⱼ(c)) Mⱼᵢ W1ⱼₖ``, ``ρⱼ = Σₖ |W1ⱼₖ| rₖ``, ``Zⱼ`` the
    exact IBP range of ``zⱼ`` over the box. A sound fast implementation only rounds this
    outward, so it must contain it. Returns (gradient per input, value)."""
    (w1, b1, act), (w2, b2, _out) = layers
    m, n = w1.shape
    c = [raw(float(v)) for v in centre]
    r = [
        _max_raw(libmp.mpf_sub(ci, raw(float(a))), libmp.mpf_sub(raw(float(b)), ci))
        for ci, a, b in zip(c, lo, hi, strict=True)
    ]
    zc = ref_affine(w1, b1, [(ci, ci) for ci in c])
    z_box = ref_affine(
        w1, b1, [(raw(float(a)), raw(float(b))) for a, b in zip(lo, hi, strict=True)]
    )
    d1 = [ref_activation_derivative(act, 1, z) for z in zc]
    d2 = [ref_activation_derivative(act, 2, z) for z in zc]
    d3 = [ref_activation_derivative(act, 3, z) for z in z_box]
    w1r = [[raw(float(w1[j, i])) for i in range(n)] for j in range(m)]
    mr = [[libmp.mpf_mul(raw(float(w2[0, j])), w1r[j][i]) for i in range(n)] for j in range(m)]
    rho = [
        _dot_point_iv([libmp.mpf_abs(w) for w in w1r[j]], [(rk, rk) for rk in r])[1]
        for j in range(m)
    ]
    half_rho2 = [libmp.mpf_shift(libmp.mpf_mul(p, p), -1) for p in rho]
    rem_t = [
        (
            libmp.mpf_mul(_min_raw(d3[j][0], libmp.fzero), half_rho2[j]),
            libmp.mpf_mul(_max_raw(d3[j][1], libmp.fzero), half_rho2[j]),
        )
        for j in range(m)
    ]
    grad: list[RawIv] = []
    for i in range(n):
        col = [mr[j][i] for j in range(m)]
        g_c = _dot_point_iv(col, d1)
        lin = libmp.fzero
        for k in range(n):
            h_ik = _dot_point_iv([libmp.mpf_mul(col[j], w1r[j][k]) for j in range(m)], d2)
            lin = libmp.mpf_add(lin, libmp.mpf_mul(_mag_raw(h_ik), r[k]))
        rem = _dot_point_iv(col, rem_t)
        g_lo = libmp.mpf_add(libmp.mpf_sub(g_c[0], lin), rem[0])
        g_hi = libmp.mpf_add(libmp.mpf_add(g_c[1], lin), rem[1])
        grad.append(_round_out((g_lo, g_hi)))
    b_c = ref_affine(w2, b2, [ref_activation(act, z) for z in zc])[0]
    spread = libmp.fzero
    for g, rk in zip(grad, r, strict=True):
        spread = libmp.mpf_add(spread, libmp.mpf_mul(_mag_raw(g), rk))
    value = _round_out((libmp.mpf_sub(b_c[0], spread), libmp.mpf_add(b_c[1], spread)))
    return grad, value


def ref_mean_value(
    value_at_centre: RawIv, gradient: list[RawIv], lo: Any, hi: Any, centre: Any
) -> RawIv:
    """``B(c) ± Σₖ mag(Gₖ) rₖ`` for a gradient enclosure ``G`` over the box (the cheap
    mean-value form of ``value_bounds_mean_value`` with ``G`` the IBP gradient)."""
    spread = libmp.fzero
    for g, cv, a, b in zip(gradient, centre, lo, hi, strict=True):
        ci = raw(float(cv))
        rk = _max_raw(libmp.mpf_sub(ci, raw(float(a))), libmp.mpf_sub(raw(float(b)), ci))
        spread = libmp.mpf_add(spread, libmp.mpf_mul(_mag_raw(g), rk))
    return _round_out(
        (libmp.mpf_sub(value_at_centre[0], spread), libmp.mpf_add(value_at_centre[1], spread))
    )
