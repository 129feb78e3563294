"""The restricted expression language for model equations: its names, functions, limits, and
what an expression of it may contain.

The language::

    expr   := number | name | "pi" | expr op expr | ("-" | "+") expr | call | "(" expr ")"
    op     := "+" | "-" | "*" | "/" | "**"   (exponent: an integer literal |n| ≤ 16, or 0.5)
    call   := f1 "(" expr ")" | "atan2(" expr "," expr ")" | ("min" | "max") "(" expr, ... ")"
    f1     := sin cos tan atan exp sqrt tanh abs

Numbers mean the exact decimal written (``0.1`` is 1/10, not the binary float nearest it).
Symbols are ``sympy.Symbol(name, real=True)`` (see :func:`symbol`), so the same name is the same
symbol everywhere in abfcert. ``x ** 0.5`` is ``sqrt(x)``. Results that leave the real numbers
(``sqrt(-1)``, ``1/0``, ``atan2(0, 0)``) are refused.

Resource limits keep hostile text cheap: ≤ 4000 characters, nesting depth ≤ 100 (a chain of
``+``/``-`` or of ``*``/``/`` counts as one level), numbers of ≤ 1100 bits (every binary64
value fits), combined powers |n| ≤ 64 (the interval compiler's limit), min/max with ≤ 8
arguments per call and ≤ 32 in all (sympy compares min/max arguments pairwise, slowly).
"""

from __future__ import annotations

import keyword
from collections.abc import Callable, Collection
from typing import Any, cast

import sympy

from abfcert.errors import ExpressionError

MAX_TEXT_LENGTH = 4000
MAX_DEPTH = 100
MAX_EXPONENT = 16
MAX_NUMBER_BITS = 1100
MAX_MINMAX_ARGS = 8
MAX_MINMAX_TOTAL = 32  # arguments over all min/max calls of one expression
MAX_POWER = 64  # combined exponents, e.g. (x**16)**4; the interval compiler's limit
MAX_ROOT = 1024  # nested sqrt: x**(1/2**k)

FUNCTIONS: dict[str, Callable[..., Any]] = {
    "sin": sympy.sin,
    "cos": sympy.cos,
    "tan": sympy.tan,
    "atan": sympy.atan,
    "exp": sympy.exp,
    "sqrt": sympy.sqrt,
    "tanh": sympy.tanh,
    "abs": sympy.Abs,
    "atan2": sympy.atan2,
    "min": sympy.Min,
    "max": sympy.Max,
}
CONSTANTS = ("pi",)
RESERVED = frozenset(FUNCTIONS) | frozenset(CONSTANTS)


def symbol(name: str) -> sympy.Symbol:
    """The one sympy symbol abfcert uses for ``name`` (real-valued)."""
    return sympy.Symbol(name, real=True)


def check_names(names: Collection[str], *, field: str) -> None:
    """Names must be identifiers that are not Python keywords, functions or ``pi``."""
    for name in names:
        if not isinstance(name, str) or not name.isidentifier() or keyword.iskeyword(name):
            raise ExpressionError(f"{name!r} is not a valid name", field=field)
        if name in RESERVED:
            raise ExpressionError(
                f"name {name!r} is reserved by the expression language", field=field
            )


_FUNCTION_CLASSES: tuple[type, ...] = (
    sympy.sin,
    sympy.cos,
    sympy.tan,
    sympy.atan,
    sympy.exp,
    sympy.tanh,
    sympy.Abs,
    sympy.atan2,
    sympy.Min,
    sympy.Max,
)


def unsupported_part(expr: object) -> str | None:
    """Why ``expr`` is not a finite real expression of the language, or None if it is.

    Iterative over the tree; numbers are exact rationals (or floats) of bounded size, powers
    have integer or dyadic exponents (what sqrt and integer powers generate)."""
    if not isinstance(expr, sympy.Basic):
        return f"not a symbolic expression ({type(expr).__name__})"
    stack: list[sympy.Basic] = [expr]
    while stack:
        e = stack.pop()
        if isinstance(e, sympy.Symbol):
            continue
        if isinstance(e, sympy.Rational):
            if max(int(e.p).bit_length(), int(e.q).bit_length()) > MAX_NUMBER_BITS:
                return "number is too large or too precise"
            continue
        if isinstance(e, sympy.Float):
            if not e.is_finite:
                return "result is not finite"
            continue
        if e is sympy.pi or e is sympy.E:
            continue
        if isinstance(e, sympy.Pow):
            exp_ = e.exp
            if not (isinstance(exp_, sympy.Rational) and _is_power_of_two(int(exp_.q))):
                return f"result contains the power {e}, outside the language"
            if abs(exp_) > MAX_POWER or exp_.q > MAX_ROOT:
                return f"combined exponent {exp_} is out of range"
            stack.append(e.base)
            continue
        if isinstance(e, (sympy.Add, sympy.Mul, *_FUNCTION_CLASSES)):
            if isinstance(e, sympy.Min | sympy.Max) and len(e.args) > MAX_MINMAX_ARGS:
                return f"min/max with more than {MAX_MINMAX_ARGS} arguments"
            stack.extend(cast(sympy.Basic, e).args)
            continue
        if e in (sympy.zoo, sympy.oo, -sympy.oo) or e is sympy.nan:
            return "result is infinite or undefined (e.g. a division by zero)"
        if e is sympy.I:
            return "result is not real"
        return f"result contains {type(e).__name__}, outside the language"
    return None


def _is_power_of_two(n: int) -> bool:
    return n > 0 and n & (n - 1) == 0
