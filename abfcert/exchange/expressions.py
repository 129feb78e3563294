"""The model's sympy expressions as ONNX operators over ``[batch, 1]`` columns.

The expressions are the ones the checker compiled (parameters already substituted, exact
rationals); the translation mirrors the checker's float evaluation
(:meth:`abfcert.interval.compiler.Program.evaluate_point`) node for node: sums and products in
sympy's argument order, negative integer powers as one division ``numerator / denominator``,
``x**n`` as ``Pow`` (``Mul(x, x)`` for n = 2), ``sqrt`` as ``Sqrt``, other rational powers as
``exp(q log x)``, ``tan`` as ``sin/cos`` (onnxruntime has no float64 ``Tan`` kernel).

Constants keep their exact values: a rational that is no float64 number (``1/L``, ``0.1``)
becomes ``Div(p, q)`` of two exact integers, which evaluates to the same correctly rounded
float as the checker's ``float(p/q)`` while its real value is the model's. Only π and rationals
whose numerator or denominator exceed 2⁵³ are rounded; they are listed in ``rounded``. ``atan2(y, x)``, which ONNX
lacks, is ``2 atan(y/(r + x))`` for x > 0 and ``2 atan((r − x)/y)`` otherwise
(r = √(x² + y²)); the checker has proved the model avoids atan2's cut (x ≤ 0, y = 0), where
the second form is well conditioned.
"""

from __future__ import annotations

import math
from fractions import Fraction

import sympy

from abfcert.errors import ExpressionError
from abfcert.exchange.affine import exact_float
from abfcert.exchange.builder import GraphBuilder

_UNARY: dict[type, str] = {
    sympy.sin: "Sin",
    sympy.cos: "Cos",
    sympy.atan: "Atan",
    sympy.exp: "Exp",
    sympy.log: "Log",
    sympy.tanh: "Tanh",
    sympy.Abs: "Abs",
}


class ExpressionCompiler:
    """Compiles sympy expressions into one graph; shared subexpressions are built once."""

    def __init__(self, b: GraphBuilder, symbols: dict[sympy.Symbol, str], batch_ref: str) -> None:
        self.b = b
        self.symbols = symbols
        self.batch_ref = batch_ref  # any [batch, 1] value: constants are broadcast against it
        self._memo: dict[sympy.Basic, str] = {}
        self.rounded: list[str] = []  # constants written as their nearest float64

    def column(self, e: sympy.Basic) -> str:
        """``e`` as a ``[batch, 1]`` value (a constant expression is broadcast)."""
        out = self(e)
        if not e.free_symbols:
            zero = self.b.op("Mul", self.batch_ref, self._number(0))
            out = self.b.op("Add", zero, out)  # 0·x + c = c exactly, with the batch's shape
        return out

    def __call__(self, e: sympy.Basic) -> str:
        if e not in self._memo:
            self._memo[e] = self._build(e)
        return self._memo[e]

    def _number(self, q: Fraction | int) -> str:
        q = Fraction(q)
        if exact_float(q) is not None:
            return self.b.const([[float(q)]], "k")
        if max(abs(q.numerator), q.denominator) <= 2**53:  # both integers are float64 numbers
            p_, q_ = (
                self.b.const([[float(q.numerator)]], "k"),
                self.b.const([[float(q.denominator)]], "k"),
            )
            return self.b.op("Div", p_, q_)
        self.rounded.append(f"{q} (as {float(q)!r})")
        return self.b.const([[float(q)]], "k")

    def _build(self, e: sympy.Basic) -> str:
        b = self.b
        if isinstance(e, sympy.Symbol):
            if e not in self.symbols:
                raise ExpressionError(f"unknown name {e.name!r}")
            return self.symbols[e]
        if isinstance(e, sympy.Rational):
            return self._number(Fraction(int(e.p), int(e.q)))
        if isinstance(e, sympy.Float):
            return self._number(Fraction(*(int(v) for v in sympy.Rational(e).as_numer_denom())))
        if e is sympy.pi:
            self.rounded.append(f"pi (as {math.pi!r})")
            return self.b.const([[math.pi]], "pi")
        if e is sympy.E:
            return b.op("Exp", self._number(1))
        if isinstance(e, sympy.Add):
            return self._fold("Add", [self(a) for a in e.args])
        if isinstance(e, sympy.Mul):
            return self._mul(e)
        if isinstance(e, sympy.Pow):
            return self._pow(e)
        if isinstance(e, sympy.tan):  # onnxruntime has no float64 Tan; sin/cos is the same function
            x = self(e.args[0])
            return b.op("Div", b.op("Sin", x), b.op("Cos", x))
        if isinstance(e, sympy.atan2):
            return self._atan2(self(e.args[0]), self(e.args[1]))
        if isinstance(e, sympy.Min | sympy.Max):
            return b.op("Min" if isinstance(e, sympy.Min) else "Max", *[self(a) for a in e.args])
        for cls, op in _UNARY.items():
            if isinstance(e, cls):
                return b.op(op, self(e.args[0]))  # type: ignore[attr-defined]
        raise ExpressionError(f"cannot write {type(e).__name__} in {e} as ONNX")

    def _fold(self, op: str, args: list[str]) -> str:
        acc = args[0]
        for a in args[1:]:
            acc = self.b.op(op, acc, a)
        return acc

    def _mul(self, e: sympy.Mul) -> str:
        num: list[str] = []
        den: list[str] = []
        for f in e.args:
            if isinstance(f, sympy.Pow) and f.exp.is_Integer and int(f.exp) < 0:
                den.append(self(sympy.Pow(f.base, -f.exp, evaluate=False)))
            else:
                num.append(self(f))
        n = self._fold("Mul", num) if num else self._number(1)
        return self.b.op("Div", n, self._fold("Mul", den)) if den else n

    def _pow(self, e: sympy.Pow) -> str:
        base, exp_ = e.args
        x = self(base)
        if exp_.is_Integer:
            n = int(exp_)
            p = self._int_pow(x, abs(n))
            return self.b.op("Div", self._number(1), p) if n < 0 else p
        if exp_ == sympy.Rational(1, 2):
            return self.b.op("Sqrt", x)
        if exp_ == sympy.Rational(-1, 2):
            return self.b.op("Div", self._number(1), self.b.op("Sqrt", x))
        if isinstance(exp_, sympy.Rational):
            q = self._number(Fraction(int(exp_.p), int(exp_.q)))
            return self.b.op("Exp", self.b.op("Mul", q, self.b.op("Log", x)))
        raise ExpressionError(f"cannot write the power {e} as ONNX")

    def _int_pow(self, x: str, n: int) -> str:
        if n == 1:
            return x
        if n == 2:
            return self.b.op("Mul", x, x)
        return self.b.op("Pow", x, self._number(n))

    def _atan2(self, y: str, x: str) -> str:
        b = self.b
        r = b.op("Sqrt", b.op("Add", b.op("Mul", x, x), b.op("Mul", y, y)))
        right = b.op("Atan", b.op("Div", y, b.op("Add", r, x)))
        left = b.op("Atan", b.op("Div", b.op("Sub", r, x), y))
        half = b.op("Where", b.op("Greater", x, self._number(0)), right, left)
        return b.op("Mul", half, self._number(2))
