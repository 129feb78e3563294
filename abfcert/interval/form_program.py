"""A compiled :class:`~abfcert.interval.compiler.Program` evaluated over affine forms.

Each node becomes a form (see :mod:`abfcert.interval.affine_form`): sums, products and integer
powers keep their linear parts; ``a/b`` is ``a · (1/b)``; the smooth unary functions use the
mean-value form with their derivative's enclosure (sin′ = cos, cos′ = −sin, tan′ = 1 + tan²,
atan′ = 1/(1 + t²), exp′ = exp, log′ = 1/t, sqrt′ = 1/(2 sqrt t), tanh′ = 1 − tanh²), and
atan and tanh also the chord-slope form (:mod:`abfcert.interval.chord`), the narrower kept.
The non-smooth or two-argument nodes (abs, min, max, atan2) fall back to the interval of their
arguments' ranges, a constant form. Every result encloses the node's exact value wherever the
program's side conditions hold; they are proved over the whole domain before any cell.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction

from abfcert.interval import affine_form as af
from abfcert.interval import chord
from abfcert.interval import elementary as iv
from abfcert.interval.activations import tanh_d1
from abfcert.interval.compiler import INTERVAL_UNARY, Program
from abfcert.interval.core import Interval, div, mul, square


def _one(x: Interval) -> Interval:
    return Interval.exact(1, x.shape)


def _recip(x: Interval) -> Interval:
    return div(_one(x), x)


def _d_recip(x: Interval) -> Interval:
    return -div(_one(x), square(x))


def _d_atan(x: Interval) -> Interval:
    return div(_one(x), _one(x) + square(x))


def _d_tan(x: Interval) -> Interval:
    return _one(x) + square(iv.tan(x))


def _d_sqrt(x: Interval) -> Interval:
    return div(_one(x), mul(Interval.exact(2, x.shape), iv.sqrt(x)))


DERIVATIVES = {
    "sin": iv.cos,
    "cos": lambda x: -iv.sin(x),
    "tan": _d_tan,
    "atan": _d_atan,
    "exp": iv.exp,
    "log": _recip,
    "sqrt": _d_sqrt,
    "tanh": tanh_d1,
}


SHAPES = {"atan": chord.ATAN, "tanh": chord.TANH}
"""The unary functions whose convexity is known: they also get the chord-slope form."""


def _power(x: af.Form, n: int) -> af.Form:
    if n == 0:
        return af.constant(Interval.exact(1, x.c.shape), x.n_symbols)
    if n < 0:
        return af.apply(_power(x, -n), _recip, _d_recip)
    if n == 1:
        return x
    half = _power(x, n // 2)
    sq = af.squared(half)
    return af.times(sq, x) if n % 2 else sq


def _constant(value: object, shape: tuple[int, ...], k: int) -> af.Form:
    if value == "pi":
        return af.constant(iv.pi(shape), k)
    assert isinstance(value, Fraction)
    return af.constant(Interval.exact(value, shape), k)


def evaluate_forms(program: Program, inputs: Sequence[af.Form]) -> list[af.Form]:
    """The program's outputs as forms; ``inputs`` (one per program input) of shape (N,)."""
    if len(inputs) != len(program.inputs):
        raise ValueError(f"expected {len(program.inputs)} inputs, got {len(inputs)}")
    shape = inputs[0].c.shape
    k = inputs[0].n_symbols
    vals: list[af.Form] = []
    for op, args, value in program.nodes:
        a = [vals[i] for i in args]
        if op == "sym":
            vals.append(inputs[int(value)])  # type: ignore[call-overload]
        elif op == "const":
            vals.append(_constant(value, shape, k))
        elif op == "add":
            vals.append(af.total(a))
        elif op == "mul":
            acc = a[0]
            for t in a[1:]:
                acc = af.times(acc, t)
            vals.append(acc)
        elif op == "div":
            vals.append(af.times(a[0], af.apply(a[1], _recip, _d_recip)))
        elif op == "pow":
            vals.append(_power(a[0], int(value)))  # type: ignore[call-overload]
        elif op in DERIVATIVES:
            vals.append(af.apply(a[0], INTERVAL_UNARY[op], DERIVATIVES[op], SHAPES.get(op)))
        else:
            vals.append(af.constant(_fallback(op, [af.range_of(t) for t in a]), k))
    return [vals[i] for i in program.outputs]


def _fallback(op: str, r: list[Interval]) -> Interval:
    if op == "atan2":
        return iv.atan2(r[0], r[1])
    if op in ("min", "max"):
        fn = iv.minimum if op == "min" else iv.maximum
        acc = r[0]
        for t in r[1:]:
            acc = fn(acc, t)
        return acc
    return INTERVAL_UNARY[op](r[0])
