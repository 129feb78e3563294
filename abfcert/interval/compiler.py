"""Compile sympy expressions into vectorised interval (and point) evaluators.

A :class:`Program` is a flat, topologically ordered list of nodes built by walking the sympy
trees once (shared subexpressions become one node). Evaluating it is a loop over the nodes with
the outward-rounded operations of :mod:`abfcert.interval`; no code is generated or executed.

While compiling, every operation that is undefined somewhere emits a :class:`SideCondition`:
division (divisor ≠ 0), ``tan`` (no pole), ``sqrt``, ``log`` and fractional powers (argument
> 0), ``atan2`` (continuous: x > 0 or y ≠ 0). :func:`prove_side_conditions` must prove each
over the whole domain before the program's values mean anything.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import sympy

from abfcert.errors import ExpressionError
from abfcert.interval import elementary as iv
from abfcert.interval.core import Interval, div, mul, pow_int
from abfcert.interval.rounding import F64

SIDE_CONDITION_KINDS = ("nonzero", "positive", "no_tan_pole", "atan2_continuous")


@dataclass(frozen=True)
class SideCondition:
    """A requirement on a subexpression, e.g. ``1 - kappa*d_e`` must be nonzero."""

    kind: str
    expr: str
    node: int
    context: str = ""
    partner: int | None = None  # atan2: the x node (``node`` is y)

    def describe(self) -> str:
        what = {
            "nonzero": f"divisor {self.expr} must be bounded away from 0",
            "positive": f"{self.expr} must be > 0",
            "no_tan_pole": f"tan({self.expr}) must stay away from its poles ±π/2 + kπ",
            "atan2_continuous": f"atan2 argument {self.expr} must avoid the origin and the cut",
        }[self.kind]
        return f"{self.context}: {what}" if self.context else what


@dataclass(frozen=True)
class _Node:
    op: str
    args: tuple[int, ...] = ()
    value: object = None  # symbol index, exact constant, or integer exponent


_UNARY: dict[type, str] = {
    sympy.sin: "sin",
    sympy.cos: "cos",
    sympy.tan: "tan",
    sympy.atan: "atan",
    sympy.exp: "exp",
    sympy.log: "log",
    sympy.tanh: "tanh",
    sympy.Abs: "abs",
}


class Program:
    """Interval and point evaluation of several sympy expressions over named inputs."""

    def __init__(
        self,
        exprs: Sequence[sympy.Expr],
        inputs: Sequence[sympy.Symbol],
        *,
        contexts: Sequence[str] | None = None,
    ) -> None:
        self.inputs = tuple(inputs)
        self._index = {s: i for i, s in enumerate(self.inputs)}
        self._nodes: list[_Node] = []
        self._memo: dict[object, int] = {}
        self._conditions: list[SideCondition] = []
        self._context = ""
        ctx = list(contexts) if contexts is not None else [""] * len(exprs)
        outs = []
        for e, c in zip(exprs, ctx, strict=True):
            self._context = c
            if not isinstance(e, sympy.Basic):  # never sympify text: parse it with systems.parser
                raise TypeError(f"Program needs sympy expressions, got {type(e).__name__}")
            outs.append(self._build(e))
        self.outputs = tuple(outs)
        self.side_conditions = tuple(self._conditions)
        self.exprs = tuple(exprs)

    # ------------------------------------------------------------------ building
    def _push(self, node: _Node, key: object) -> int:
        if key in self._memo:
            return self._memo[key]
        self._nodes.append(node)
        self._memo[key] = len(self._nodes) - 1
        return len(self._nodes) - 1

    def _cond(self, kind: str, expr: sympy.Expr, node: int, partner: int | None = None) -> None:
        sc = SideCondition(kind, str(expr), node, self._context, partner)
        if sc not in self._conditions:
            self._conditions.append(sc)

    def _const(self, q: Fraction | str) -> int:
        return self._push(_Node("const", (), q), ("const", q))

    def _build(self, e: sympy.Basic) -> int:
        key = ("expr", e)
        if key in self._memo:
            return self._memo[key]
        idx = self._build_uncached(e)
        self._memo[key] = idx
        return idx

    def _build_uncached(self, e: sympy.Basic) -> int:
        if isinstance(e, sympy.Symbol):
            if e not in self._index:
                raise ExpressionError(f"unknown name {e.name!r}", field=self._context or None)
            return self._push(_Node("sym", (), self._index[e]), ("sym", e))
        if e is sympy.pi:
            return self._const("pi")
        if e is sympy.E:
            one = self._const(Fraction(1))
            return self._push(_Node("exp", (one,)), ("exp", one))
        if isinstance(e, sympy.Rational):  # Integer included
            return self._const(Fraction(int(e.p), int(e.q)))
        if isinstance(e, sympy.Float):
            return self._const(Fraction(*sympy.Rational(e).as_numer_denom()))
        if isinstance(e, sympy.Add):
            args = tuple(self._build(a) for a in e.args)
            return self._push(_Node("add", args), ("add", args))
        if isinstance(e, sympy.Mul):
            return self._build_mul(e)
        if isinstance(e, sympy.Pow):
            return self._build_pow(e)
        if isinstance(e, sympy.atan2):
            y, x = (self._build(a) for a in e.args)
            self._cond("atan2_continuous", e, y, partner=x)
            return self._push(_Node("atan2", (y, x)), ("atan2", y, x))
        if isinstance(e, sympy.Min | sympy.Max):
            op = "min" if isinstance(e, sympy.Min) else "max"
            args = tuple(self._build(a) for a in e.args)
            return self._push(_Node(op, args), (op, args))
        for cls, op in _UNARY.items():
            if isinstance(e, cls):
                (arg_e,) = e.args  # type: ignore[attr-defined]
                a = self._build(arg_e)
                if op == "tan":
                    self._cond("no_tan_pole", arg_e, a)
                elif op == "log":
                    self._cond("positive", arg_e, a)
                return self._push(_Node(op, (a,)), (op, a))
        raise ExpressionError(
            f"unsupported operation {type(e).__name__} in {e}", field=self._context or None
        )

    def _build_mul(self, e: sympy.Mul) -> int:
        num: list[int] = []
        den: list[tuple[int, sympy.Expr]] = []
        for f in e.args:
            if isinstance(f, sympy.Pow) and f.exp.is_Integer and int(f.exp) < 0:
                base = self._build_pow(sympy.Pow(f.base, -f.exp, evaluate=False))
                den.append((base, f.base ** (-f.exp)))
            else:
                num.append(self._build(f))
        n = (
            num[0]
            if len(num) == 1
            else (
                self._const(Fraction(1))
                if not num
                else self._push(_Node("mul", tuple(num)), ("mul", tuple(num)))
            )
        )
        if not den:
            return n
        if len(den) == 1:
            d, d_expr = den[0]
        else:
            d = self._push(
                _Node("mul", tuple(i for i, _ in den)), ("mul", tuple(i for i, _ in den))
            )
            d_expr = sympy.Mul(*[x for _, x in den])
        self._cond("nonzero", d_expr, d)
        return self._push(_Node("div", (n, d)), ("div", n, d))

    def _build_pow(self, e: sympy.Pow) -> int:
        base_e, exp_e = e.args
        if exp_e.is_Integer:
            n = int(exp_e)
            if abs(n) > 64:
                raise ExpressionError(f"power {n} is too large", field=self._context or None)
            b = self._build(base_e)
            if n < 0:
                p = self._push(_Node("pow", (b,), -n), ("pow", b, -n))
                self._cond("nonzero", base_e, b)
                one = self._const(Fraction(1))
                return self._push(_Node("div", (one, p)), ("div", one, p))
            return self._push(_Node("pow", (b,), n), ("pow", b, n))
        if exp_e == sympy.Rational(1, 2):
            b = self._build(base_e)
            self._cond("positive", base_e, b)
            return self._push(_Node("sqrt", (b,)), ("sqrt", b))
        if exp_e == sympy.Rational(-1, 2):
            b = self._build(base_e)
            self._cond("positive", base_e, b)
            s = self._push(_Node("sqrt", (b,)), ("sqrt", b))
            one = self._const(Fraction(1))
            return self._push(_Node("div", (one, s)), ("div", one, s))
        if isinstance(exp_e, sympy.Rational):
            # x**(p/q) = exp((p/q) log x) for x > 0
            b = self._build(base_e)
            self._cond("positive", base_e, b)
            lg = self._push(_Node("log", (b,)), ("log", b))
            q = self._const(Fraction(int(exp_e.p), int(exp_e.q)))
            m = self._push(_Node("mul", (q, lg)), ("mul", (q, lg)))
            return self._push(_Node("exp", (m,)), ("exp", m))
        raise ExpressionError(f"unsupported exponent {exp_e} in {e}", field=self._context or None)

    # ------------------------------------------------------------------ evaluation
    @property
    def n_nodes(self) -> int:
        return len(self._nodes)

    @property
    def nodes(self) -> tuple[tuple[str, tuple[int, ...], object], ...]:
        """The nodes in evaluation order as ``(op, argument nodes, value)`` (for evaluators in
        other arithmetics, e.g. :mod:`abfcert.interval.form_program`)."""
        return tuple((n.op, n.args, n.value) for n in self._nodes)

    def evaluate_nodes(self, inputs: Sequence[Interval]) -> list[Interval]:
        """Interval value of every node; inputs broadcast against each other."""
        if len(inputs) != len(self.inputs):
            raise ValueError(f"expected {len(self.inputs)} inputs, got {len(inputs)}")
        shape = np.broadcast_shapes(*(x.shape for x in inputs)) if inputs else ()
        vals: list[Interval] = []
        for node in self._nodes:
            vals.append(_eval_interval(node, vals, inputs, shape))
        return vals

    def evaluate(self, inputs: Sequence[Interval]) -> list[Interval]:
        vals = self.evaluate_nodes(inputs)
        return [vals[i] for i in self.outputs]

    def evaluate_point(self, inputs: Sequence[F64]) -> list[F64]:
        """Plain float evaluation (for simulation and searches, never for proofs)."""
        vals: list[F64] = []
        arrs = [np.asarray(x, dtype=np.float64) for x in inputs]
        shape = np.broadcast_shapes(*(x.shape for x in arrs)) if arrs else ()
        with np.errstate(all="ignore"):
            for node in self._nodes:
                vals.append(_eval_point(node, vals, arrs, shape))
        return [np.broadcast_to(vals[i], shape).copy() for i in self.outputs]


def _const_interval(value: object, shape: tuple[int, ...]) -> Interval:
    if value == "pi":
        return iv.pi(shape)
    assert isinstance(value, Fraction)
    return Interval.exact(value, shape)


def _eval_interval(
    node: _Node, vals: list[Interval], inputs: Sequence[Interval], shape: tuple[int, ...]
) -> Interval:
    op = node.op
    a = [vals[i] for i in node.args]
    if op == "sym":
        x = inputs[int(node.value)]  # type: ignore[call-overload]
        return Interval(np.broadcast_to(x.lo, shape), np.broadcast_to(x.hi, shape))
    if op == "const":
        return _const_interval(node.value, shape)
    if op == "add":
        acc = a[0]
        for t in a[1:]:
            acc = acc + t
        return acc
    if op == "mul":
        acc = a[0]
        for t in a[1:]:
            acc = mul(acc, t)
        return acc
    if op == "div":
        return div(a[0], a[1])
    if op == "pow":
        return pow_int(a[0], int(node.value))  # type: ignore[call-overload]
    if op == "atan2":
        return iv.atan2(a[0], a[1])
    if op == "min":
        acc = a[0]
        for t in a[1:]:
            acc = iv.minimum(acc, t)
        return acc
    if op == "max":
        acc = a[0]
        for t in a[1:]:
            acc = iv.maximum(acc, t)
        return acc
    return INTERVAL_UNARY[op](a[0])


INTERVAL_UNARY: dict[str, Callable[[Interval], Interval]] = {  # also the form evaluator's
    "sin": iv.sin,
    "cos": iv.cos,
    "tan": iv.tan,
    "atan": iv.atan,
    "exp": iv.exp,
    "log": iv.log,
    "tanh": iv.tanh,
    "abs": iv.abs_,
    "sqrt": iv.sqrt,
}

_POINT_UNARY: dict[str, Callable[[F64], F64]] = {
    "sin": np.sin,
    "cos": np.cos,
    "tan": np.tan,
    "atan": np.arctan,
    "exp": np.exp,
    "log": np.log,
    "tanh": np.tanh,
    "abs": np.abs,
    "sqrt": np.sqrt,
}


def _float(q: object) -> float:
    """The float nearest an exact constant, ±inf beyond the largest float."""
    assert isinstance(q, Fraction)
    try:
        return float(q)
    except OverflowError:
        return math.inf if q > 0 else -math.inf


def _eval_point(node: _Node, vals: list[F64], inputs: Sequence[F64], shape: tuple[int, ...]) -> F64:
    op = node.op
    a = [vals[i] for i in node.args]
    if op == "sym":
        return inputs[int(node.value)]  # type: ignore[call-overload]
    if op == "const":
        return np.full(shape, np.pi if node.value == "pi" else _float(node.value))
    if op == "add":
        return np.sum(np.broadcast_arrays(*a), axis=0) if len(a) > 2 else a[0] + a[1]
    if op == "mul":
        acc = a[0]
        for t in a[1:]:
            acc = acc * t
        return acc
    if op == "div":
        return a[0] / a[1]
    if op == "pow":
        return a[0] ** int(node.value)  # type: ignore[call-overload, no-any-return]
    if op == "atan2":
        return np.arctan2(a[0], a[1])
    if op == "min":
        return np.minimum.reduce(np.broadcast_arrays(*a))  # type: ignore[no-any-return]
    if op == "max":
        return np.maximum.reduce(np.broadcast_arrays(*a))  # type: ignore[no-any-return]
    return _POINT_UNARY[op](a[0])


# ---------------------------------------------------------------------- side conditions
@dataclass(frozen=True)
class SideConditionResult:
    condition: SideCondition
    proved: bool
    boxes_used: int
    counterexample_box: tuple[tuple[float, float], ...] | None = None

    def describe(self) -> str:
        status = "proved" if self.proved else "NOT proved"
        return f"{self.condition.describe()} — {status} ({self.boxes_used} boxes)"


def _holds(cond: SideCondition, vals: list[Interval]) -> np.ndarray:
    return np.asarray(_holds_any(cond, vals), dtype=bool)


def _holds_any(cond: SideCondition, vals: list[Interval]) -> object:
    v = vals[cond.node]
    if cond.kind == "nonzero":
        return (v.lo > 0.0) | (v.hi < 0.0)
    if cond.kind == "positive":
        return v.lo > 0.0
    if cond.kind == "no_tan_pole":
        return ~iv._contains_phase(v, np.pi / 2, np.pi) & ~iv._periodic_unsafe(v, np.pi)
    if cond.kind == "atan2_continuous":
        assert cond.partner is not None
        x = vals[cond.partner]
        return (x.lo > 0.0) | (v.lo > 0.0) | (v.hi < 0.0)
    raise AssertionError(cond.kind)


def prove_side_conditions(
    program: Program,
    box: Sequence[tuple[float, float]],
    *,
    max_boxes: int = 1 << 14,
) -> list[SideConditionResult]:
    """Prove each side condition over the whole ``box`` (one (lo, hi) per input), bisecting
    the widest dimension (relative to the box) of the sub-boxes that fail, within a budget."""
    lo0 = np.array([b[0] for b in box], dtype=np.float64)
    hi0 = np.array([b[1] for b in box], dtype=np.float64)
    scale = np.where(hi0 > lo0, hi0 - lo0, 1.0)
    results = []
    for cond in program.side_conditions:
        los, his = lo0[None, :], hi0[None, :]
        used = 0
        proved = False
        witness = None
        while True:
            used += los.shape[0]
            vals = program.evaluate_nodes([Interval(los[:, i], his[:, i]) for i in range(lo0.size)])
            ok = _holds(cond, vals)
            if ok.all():
                proved = True
                break
            los, his = los[~ok], his[~ok]
            widths = (his - los) / scale
            if used + 2 * los.shape[0] > max_boxes or not (widths > 0).any():
                witness = tuple((float(a), float(b)) for a, b in zip(los[0], his[0], strict=True))
                break
            axis = np.argmax(widths, axis=1)
            rows = np.arange(los.shape[0])
            mid = 0.5 * (los[rows, axis] + his[rows, axis])
            left_hi = his.copy()
            left_hi[rows, axis] = mid
            right_lo = los.copy()
            right_lo[rows, axis] = mid
            los = np.concatenate([los, right_lo])
            his = np.concatenate([left_hi, his])
        results.append(SideConditionResult(cond, proved, used, witness))
    return results
