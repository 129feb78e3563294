"""The parser of the restricted expression language (:mod:`~abfcert.systems.language`).

An equation is one Python *expression* over declared names, parsed with :func:`ast.parse`
and walked against a whitelist that builds sympy objects directly. Nothing is evaluated,
``sympy.sympify`` never sees the text, and anything outside the whitelist is refused with an
:class:`~abfcert.errors.ExpressionError` naming the field and the construct.

sympy applies its automatic simplifications while building (``x/x`` is 1, ``sin(-x)`` is
``-sin(x)``); the parsed expression is the model, and :func:`~abfcert.systems.printer.to_text`
renders it back so that what is embedded in a certificate is exactly what was checked.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Callable, Collection
from fractions import Fraction
from typing import Any, cast

import sympy

from abfcert.errors import ExpressionError
from abfcert.systems.language import (
    FUNCTIONS,
    MAX_DEPTH,
    MAX_EXPONENT,
    MAX_MINMAX_ARGS,
    MAX_MINMAX_TOTAL,
    MAX_NUMBER_BITS,
    MAX_TEXT_LENGTH,
    check_names,
    symbol,
    unsupported_part,
)

_FLOAT_LITERAL = re.compile(r"(?:\d+\.?\d*|\.\d+)(?:[eE]([+-]?\d+))?")
_MAX_DECIMAL_EXPONENT = 400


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
