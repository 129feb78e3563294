"""The printer of the restricted expression language: ``parse_expression(to_text(e))`` is
``e``, so what a certificate embeds is exactly what was checked."""

from __future__ import annotations

from fractions import Fraction
from typing import cast

import sympy

from abfcert.errors import ExpressionError
from abfcert.systems.language import MAX_EXPONENT, unsupported_part

_ADD, _MUL, _POW, _ATOM = 1, 2, 4, 5


def to_text(expr: sympy.Expr) -> str:
    """Render ``expr`` in the restricted language; ``parse_expression(to_text(e))`` equals ``e``.

    Floats are written as their exact decimal expansion (every binary64 value has one), so
    the text means the float exactly; integer powers above 16 are split into factors."""
    problem = unsupported_part(expr)
    if problem is not None:
        raise ExpressionError(f"cannot render {expr}: {problem}")
    return _render(expr)[0]


def _wrap(part: tuple[str, int], minimum: int) -> str:
    text, prec = part
    return text if prec >= minimum else f"({text})"


def _render(e: sympy.Basic) -> tuple[str, int]:
    if isinstance(e, sympy.Symbol):
        return str(e.name), _ATOM
    if isinstance(e, sympy.Rational | sympy.Float):
        return _render_number(e)
    if e is sympy.pi:
        return "pi", _ATOM
    if e is sympy.E:
        return "exp(1)", _ATOM
    if isinstance(e, sympy.Add):
        return _render_add(e)
    if isinstance(e, sympy.Mul):
        return _render_mul(e)
    if isinstance(e, sympy.Pow):
        return _render_pow(e)
    return _render_call(e)


def _render_number(e: sympy.Basic) -> tuple[str, int]:
    if isinstance(e, sympy.Float):
        text = _exact_decimal(Fraction(*(int(v) for v in sympy.Rational(e).as_numer_denom())))
    elif isinstance(e, sympy.Integer):
        text = str(int(e.p))
    else:
        q = sympy.Rational(e)
        text = f"{int(q.p)}/{int(q.q)}"
        return (text, _MUL) if q.p > 0 else (text, _ADD)
    return (text, _ATOM) if not text.startswith("-") else (text, _ADD)


def _exact_decimal(q: Fraction) -> str:
    """The finite decimal expansion of a rational whose denominator is 2^a 5^b."""
    sign = "-" if q < 0 else ""
    q = abs(q)
    rest, twos, fives = q.denominator, 0, 0
    while rest % 2 == 0:
        rest, twos = rest // 2, twos + 1
    while rest % 5 == 0:
        rest, fives = rest // 5, fives + 1
    if rest != 1:
        raise ExpressionError(f"{q} has no finite decimal expansion")
    digits = max(twos, fives)
    scaled = str(q.numerator * (10**digits // q.denominator))
    if digits == 0:
        return sign + scaled
    scaled = scaled.rjust(digits + 1, "0")
    return f"{sign}{scaled[:-digits]}.{scaled[-digits:]}"


def _is_negative_term(e: sympy.Basic) -> bool:
    if isinstance(e, sympy.Number):
        return bool(e < 0)
    if isinstance(e, sympy.Mul):
        coeff = e.as_coeff_Mul()[0]
        return bool(coeff < 0)
    return False


def _render_add(e: sympy.Add) -> tuple[str, int]:
    parts: list[str] = []
    for i, term in enumerate(e.as_ordered_terms()):
        if i and _is_negative_term(term):
            parts.append("-")
            parts.append(_wrap(_render(-term), _MUL))
        else:
            if i:
                parts.append("+")
            parts.append(_wrap(_render(term), _ADD if i == 0 else _MUL))
    return " ".join(parts), _ADD


def _render_mul(e: sympy.Mul) -> tuple[str, int]:
    coeff, rest = e.as_coeff_Mul()
    negative = bool(coeff < 0)
    coeff = -coeff if negative else coeff
    numerator: list[str] = []
    denominator: list[str] = []
    factors = sympy.Mul.make_args(rest)
    # "1/(2*(x + y))" would parse as 1/(2*x + 2*y): sympy distributes a number over a sum.
    sum_below = any(
        isinstance(f, sympy.Pow) and f.exp == -1 and isinstance(f.base, sympy.Add) for f in factors
    )
    if isinstance(coeff, sympy.Rational) and not isinstance(coeff, sympy.Integer):
        if sum_below:
            numerator.append(f"({int(coeff.p)}/{int(coeff.q)})")
        else:
            if coeff.p != 1:
                numerator.append(str(int(coeff.p)))
            denominator.append(str(int(coeff.q)))
    elif coeff != 1:
        numerator.append(_wrap(_render(coeff), _POW))
    for f in factors:
        if isinstance(f, sympy.Pow) and f.exp.is_negative:
            denominator.append(_wrap(_render(sympy.Pow(f.base, -f.exp)), _POW))
        else:
            numerator.append(_wrap(_render(f), _MUL + 1))
    num = "*".join(numerator) if numerator else "1"
    if denominator:
        den = denominator[0] if len(denominator) == 1 else "(" + "*".join(denominator) + ")"
        num = f"{num}/{den}"
    if negative:
        # "-(a + b)*c" would parse as (-(a + b))*c, which sympy distributes into (-a - b)*c.
        return ("-(" + num + ")" if num.startswith("(") else "-" + num), _ADD
    return num, _MUL


def _render_pow(e: sympy.Pow) -> tuple[str, int]:
    base, exp_ = e.base, sympy.Rational(e.exp)
    if exp_ < 0:
        return "1/" + _wrap(_render_pow_positive(base, -exp_), _POW), _MUL
    return _render_pow_positive(base, exp_)


def _render_pow_positive(base: sympy.Basic, exp_: sympy.Rational) -> tuple[str, int]:
    inner = _render(base)
    q = int(exp_.q)
    while q > 1:
        inner = (f"sqrt({inner[0]})", _ATOM)
        q //= 2
    p = int(exp_.p)
    if p == 1:
        return inner
    base_text = _wrap(inner, _ATOM)
    chunks = [MAX_EXPONENT] * (p // MAX_EXPONENT) + ([p % MAX_EXPONENT] if p % MAX_EXPONENT else [])
    parts = [base_text if c == 1 else f"{base_text}**{c}" for c in chunks]
    return ("*".join(parts), _MUL) if len(parts) > 1 else (parts[0], _POW)


_CALL_NAMES: dict[type, str] = {
    sympy.sin: "sin",
    sympy.cos: "cos",
    sympy.tan: "tan",
    sympy.atan: "atan",
    sympy.exp: "exp",
    sympy.tanh: "tanh",
    sympy.Abs: "abs",
    sympy.atan2: "atan2",
    sympy.Min: "min",
    sympy.Max: "max",
}


def _render_call(e: sympy.Basic) -> tuple[str, int]:
    for cls, name in _CALL_NAMES.items():
        if isinstance(e, cls):
            args = ", ".join(_render(a)[0] for a in cast(sympy.Basic, e).args)
            return f"{name}({args})", _ATOM
    raise ExpressionError(f"cannot render {type(e).__name__} in the expression language")
