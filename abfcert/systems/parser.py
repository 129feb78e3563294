"""The restricted expression language for model equations, and its printer.

An equation is one Python *expression* over declared names, parsed with :func:`ast.parse`
and walked against a whitelist that builds sympy objects directly. Nothing is evaluated,
``sympy.sympify`` never sees the text, and anything outside the whitelist is refused with an
:class:`~abfcert.errors.ExpressionError` naming the field and the construct.

The language::

    expr   := number | name | "pi" | expr op expr | ("-" | "+") expr | call | "(" expr ")"
    op     := "+" | "-" | "*" | "/" | "**"   (exponent: an integer literal |n| ≤ 16, or 0.5)
    call   := f1 "(" expr ")" | "atan2(" expr "," expr ")" | ("min" | "max") "(" expr, ... ")"
    f1     := sin cos tan atan exp sqrt tanh abs

Numbers mean the exact decimal written (``0.1`` is 1/10, not the binary float nearest it).
Symbols are ``sympy.Symbol(name, real=True)`` (see :func:`symbol`), so the same name is the same
symbol everywhere in abfcert. ``x ** 0.5`` is ``sqrt(x)``.

sympy applies its automatic simplifications while building (``x/x`` is 1, ``sin(-x)`` is
``-sin(x)``); the parsed expression is the model, and :func:`to_text` renders it back so that
what is embedded in a certificate is exactly what was checked. Results that leave the real
numbers (``sqrt(-1)``, ``1/0``, ``atan2(0, 0)``) are refused.

Resource limits keep hostile text cheap: ≤ 4000 characters, nesting depth ≤ 100 (a chain of
``+``/``-`` or of ``*``/``/`` counts as one level), numbers of ≤ 1100 bits (every binary64
value fits), combined powers |n| ≤ 64 (the interval compiler's limit), min/max with ≤ 8
arguments per call and ≤ 32 in all (sympy compares min/max arguments pairwise, slowly).
"""

from __future__ import annotations

import ast
import keyword
import re
from collections.abc import Callable, Collection
from fractions import Fraction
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

_FLOAT_LITERAL = re.compile(r"(?:\d+\.?\d*|\.\d+)(?:[eE]([+-]?\d+))?")
_MAX_DECIMAL_EXPONENT = 400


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


def parse_expression(text: str, names: Collection[str], *, field: str) -> sympy.Expr:
    """Parse ``text`` in the restricted language over ``names`` into a sympy expression."""
    if not isinstance(text, str):
        raise ExpressionError("an expression must be a string", field=field)
    if len(text) > MAX_TEXT_LENGTH:
        raise ExpressionError(
            f"expression is {len(text)} characters long (limit {MAX_TEXT_LENGTH})", field=field
        )
    check_names(names, field=field)
    source = text.strip()
    if not source:
        raise ExpressionError("expression is empty", field=field)
    try:
        tree = ast.parse(source, mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"syntax error: {exc.msg}", field=field) from None
    except (RecursionError, MemoryError):
        raise ExpressionError("expression is too deeply nested to parse", field=field) from None
    except ValueError as exc:
        raise ExpressionError(f"cannot parse: {exc}", field=field) from None
    depth = _depth(tree.body)
    if depth > MAX_DEPTH:
        raise ExpressionError(
            f"expression nests {depth} levels deep (limit {MAX_DEPTH})", field=field
        )
    return _Builder(source, frozenset(names), field).build(tree.body)


# ---------------------------------------------------------------------------- depth
_ADDITIVE = (ast.Add, ast.Sub)
_MULTIPLICATIVE = (ast.Mult, ast.Div)


def _chain_group(node: ast.AST) -> type | None:
    if isinstance(node, ast.BinOp):
        if isinstance(node.op, _ADDITIVE):
            return ast.Add
        if isinstance(node.op, _MULTIPLICATIVE):
            return ast.Mult
    return None


def _depth(root: ast.AST) -> int:
    """Nesting depth, iteratively (no recursion on hostile input); a left-nested chain of one
    operator group (``a + b - c + ...``) counts as a single level."""
    best = 0
    stack: list[tuple[ast.AST, int]] = [(root, 1)]
    while stack:
        node, level = stack.pop()
        best = max(best, level)
        if best > MAX_DEPTH:
            return best
        group = _chain_group(node)
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.operator | ast.unaryop | ast.expr_context):
                continue
            same_chain = (
                group is not None
                and isinstance(node, ast.BinOp)
                and child is node.left
                and _chain_group(child) is group
            )
            stack.append((child, level if same_chain else level + 1))
    return best


# ---------------------------------------------------------------------------- builder
class _Builder:
    """Walks a depth-checked AST and builds sympy objects, refusing everything else."""

    def __init__(self, source: str, names: frozenset[str], field: str) -> None:
        self.source = source
        self.names = names
        self.field = field
        self.minmax_args = 0

    def fail(self, node: ast.AST, message: str) -> ExpressionError:
        segment = ast.get_source_segment(self.source, node) or type(node).__name__
        segment = " ".join(segment.split())
        if len(segment) > 40:
            segment = segment[:37] + "..."
        col = getattr(node, "col_offset", None)
        where = f" at column {col + 1}" if isinstance(col, int) else ""
        return ExpressionError(f"{message}: {segment!r}{where}", field=self.field)

    def build(self, node: ast.AST) -> sympy.Expr:
        result = self._build(node)
        self._check_result(node, result)
        return result

    def _build(self, node: ast.AST) -> sympy.Expr:
        if isinstance(node, ast.Constant):
            return self._number(node)
        if isinstance(node, ast.Name):
            return self._name(node)
        if isinstance(node, ast.UnaryOp):
            return self._unary(node)
        if isinstance(node, ast.BinOp):
            return self._binop(node)
        if isinstance(node, ast.Call):
            return self._call(node)
        raise self.fail(node, f"{_describe(node)} is not allowed")

    def _checked(self, node: ast.AST, make: Callable[..., Any], *args: sympy.Expr) -> sympy.Expr:
        try:
            result = make(*args)
        except Exception as exc:  # sympy may raise almost anything on degenerate input
            raise self.fail(node, f"cannot build this expression ({exc})") from None
        self._check_result(node, result)
        return cast(sympy.Expr, result)

    def _check_result(self, node: ast.AST, result: object) -> None:
        """Every subexpression must be finite, real and printable back into the language."""
        problem = unsupported_part(result)
        if problem is not None:
            raise self.fail(node, problem)

    def _number(self, node: ast.Constant) -> sympy.Expr:
        value = node.value
        if type(value) is int:
            if value.bit_length() > MAX_NUMBER_BITS:
                raise self.fail(node, "number is too large")
            return sympy.Integer(value)
        if type(value) is float:
            return self._decimal(node)
        raise self.fail(node, f"{type(value).__name__} literal is not allowed")

    def _decimal(self, node: ast.Constant) -> sympy.Expr:
        raw = ast.get_source_segment(self.source, node) or ""
        text = raw.replace("_", "")
        match = _FLOAT_LITERAL.fullmatch(text)
        if match is None:
            raise self.fail(node, "unsupported number literal")
        exponent = match.group(1)
        if exponent is not None and abs(int(exponent)) > _MAX_DECIMAL_EXPONENT:
            raise self.fail(node, "number exponent is out of range")
        exact = Fraction(text)
        if max(exact.numerator.bit_length(), exact.denominator.bit_length()) > MAX_NUMBER_BITS:
            raise self.fail(node, "number is too large or too precise")
        return sympy.Rational(exact.numerator, exact.denominator)

    def _name(self, node: ast.Name) -> sympy.Expr:
        if node.id in self.names:
            return symbol(node.id)
        if node.id == "pi":
            return cast(sympy.Expr, sympy.pi)
        if node.id in FUNCTIONS:
            raise self.fail(node, f"function {node.id} used without arguments")
        raise self.fail(node, f"unknown name {node.id!r}")

    def _unary(self, node: ast.UnaryOp) -> sympy.Expr:
        if isinstance(node.op, ast.USub):
            operand = self._build(node.operand)
            return self._checked(node, sympy.Mul, sympy.S.NegativeOne, operand)
        if isinstance(node.op, ast.UAdd):
            return self._build(node.operand)
        raise self.fail(node, f"operator {_OP_SYMBOL.get(type(node.op), '?')} is not allowed")

    def _binop(self, node: ast.BinOp) -> sympy.Expr:
        if isinstance(node.op, ast.Pow):
            return self._power(node)
        group = _chain_group(node)
        if group is None:
            raise self.fail(node, f"operator {_OP_SYMBOL.get(type(node.op), '?')} is not allowed")
        # Walk the left spine iteratively so a long sum or product costs no recursion.
        operands: list[tuple[ast.operator, ast.AST]] = []
        current: ast.AST = node
        while isinstance(current, ast.BinOp) and _chain_group(current) is group:
            operands.append((current.op, current.right))
            current = current.left
        terms = [self._build(current)]
        for op, right in reversed(operands):
            value = self._build(right)
            if isinstance(op, ast.Sub):
                value = self._checked(right, sympy.Mul, sympy.S.NegativeOne, value)
            elif isinstance(op, ast.Div):
                value = self._checked(right, sympy.Pow, value, sympy.S.NegativeOne)
            terms.append(value)
        return self._checked(node, sympy.Add if group is ast.Add else sympy.Mul, *terms)

    def _power(self, node: ast.BinOp) -> sympy.Expr:
        exponent = _literal_exponent(node.right)
        if exponent is None:
            raise self.fail(
                node.right,
                f"exponent must be an integer literal with |n| <= {MAX_EXPONENT} or 0.5",
            )
        base = self._build(node.left)
        if isinstance(base, sympy.Rational) and exponent.denominator == 1:
            bits = abs(exponent.numerator) * max(base.p.bit_length(), base.q.bit_length())
            if bits > MAX_NUMBER_BITS:
                raise self.fail(node, "numeric power is too large")
        power = sympy.Rational(exponent.numerator, exponent.denominator)
        return self._checked(node, sympy.Pow, base, power)

    def _call(self, node: ast.Call) -> sympy.Expr:
        if not isinstance(node.func, ast.Name):
            raise self.fail(node, "only the whitelisted functions may be called")
        name = node.func.id
        if name not in FUNCTIONS:
            what = "a name, not a function" if name in self.names else "not an allowed function"
            raise self.fail(node, f"{name} is {what}")
        if node.keywords:
            raise self.fail(node, f"{name} takes no keyword arguments")
        if any(isinstance(a, ast.Starred) for a in node.args):
            raise self.fail(node, f"{name} takes no starred arguments")
        n = len(node.args)
        if name in ("min", "max"):
            if not 2 <= n <= MAX_MINMAX_ARGS:
                raise self.fail(node, f"{name} takes 2 to {MAX_MINMAX_ARGS} arguments, got {n}")
            self.minmax_args += n
            if self.minmax_args > MAX_MINMAX_TOTAL:
                raise self.fail(
                    node, f"more than {MAX_MINMAX_TOTAL} min/max arguments in one expression"
                )
        elif n != (2 if name == "atan2" else 1):
            raise self.fail(
                node, f"{name} takes {2 if name == 'atan2' else 1} argument(s), got {n}"
            )
        args = [self._build(a) for a in node.args]
        return self._checked(node, FUNCTIONS[name], *args)


def _literal_exponent(node: ast.AST) -> Fraction | None:
    """The exponent if it is an allowed literal: a signed integer |n| ≤ 16, or 0.5."""
    sign = 1
    while isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
        if isinstance(node.op, ast.USub):
            sign = -sign
        node = node.operand
    if not isinstance(node, ast.Constant):
        return None
    if type(node.value) is int and abs(node.value) <= MAX_EXPONENT:
        return Fraction(sign * node.value)
    if type(node.value) is float and node.value == 0.5 and sign == 1:
        return Fraction(1, 2)
    return None


_OP_SYMBOL: dict[type, str] = {
    ast.Mod: "%",
    ast.FloorDiv: "//",
    ast.MatMult: "@",
    ast.LShift: "<<",
    ast.RShift: ">>",
    ast.BitAnd: "&",
    ast.BitOr: "|",
    ast.BitXor: "^",
    ast.Not: "not",
    ast.Invert: "~",
}


def _describe(node: ast.AST) -> str:
    names = {
        ast.Attribute: "attribute access",
        ast.Subscript: "subscript",
        ast.Lambda: "lambda",
        ast.IfExp: "conditional expression",
        ast.Compare: "comparison",
        ast.BoolOp: "boolean operator",
        ast.NamedExpr: "assignment expression",
        ast.Starred: "starred expression",
        ast.JoinedStr: "f-string",
    }
    return names.get(type(node), f"{type(node).__name__} expression")


# ---------------------------------------------------------------------------- whitelist of results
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


# ---------------------------------------------------------------------------- printer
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
