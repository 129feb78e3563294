"""The expression compiler: random expression trees against mpmath, and side conditions."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
import sympy
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from abfcert.errors import ExpressionError
from abfcert.interval import Interval, Program, prove_side_conditions
from tests.reference import UnsupportedExpression

from .containment import check_program

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")

SYMS = sympy.symbols("x0 x1 x2", real=True)
CONSTANTS = [
    sympy.Integer(0),
    sympy.Integer(1),
    sympy.Integer(-3),
    sympy.Integer(7),
    sympy.Rational(1, 3),
    sympy.Rational(-2, 7),
    sympy.Rational(1, 10),
    sympy.Float("0.1"),
    sympy.Float("2.5"),
    sympy.Float("-1e-3"),
    sympy.pi,
    sympy.E,
]
"""Non-dyadic rationals, decimals (a sympy Float means its exact binary value), π and e."""

_UNARY = [sympy.sin, sympy.cos, sympy.tan, sympy.atan, sympy.exp, sympy.sqrt, sympy.tanh, sympy.Abs]
_BINARY = [
    lambda a, b: a + b,
    lambda a, b: a - b,
    lambda a, b: a * b,
    lambda a, b: a / b,
    sympy.atan2,
    sympy.Min,
    sympy.Max,
]


def _apply(fn: Callable[..., sympy.Expr], *args: object) -> sympy.Expr:
    """``fn(*args)``, or ``nan`` when sympy's own evaluation fails or a child is ``nan``
    (such trees are rejected later)."""
    if any(a is sympy.nan for a in args):
        return sympy.nan
    try:
        return fn(*args)
    except (TypeError, ValueError, ZeroDivisionError, RecursionError):
        return sympy.nan


_LEAVES = st.one_of(st.sampled_from(SYMS), st.sampled_from(CONSTANTS))


@st.composite
def expressions(draw: st.DrawFn, depth: int | None = None) -> sympy.Expr:
    """A random tree of whitelisted operations, up to ``depth`` levels (drawn from 2..4)."""
    if depth is None:
        depth = draw(st.integers(2, 4))
    if depth == 0 or draw(st.integers(0, 5)) == 0:
        return draw(_LEAVES)
    kind = draw(st.sampled_from(["binary", "binary", "unary", "pow"]))
    if kind == "binary":
        fn = draw(st.sampled_from(_BINARY))
        return _apply(fn, draw(expressions(depth - 1)), draw(expressions(depth - 1)))
    if kind == "unary":
        return _apply(draw(st.sampled_from(_UNARY)), draw(expressions(depth - 1)))
    n = draw(st.integers(-3, 5))
    return _apply(lambda b: b**n, draw(expressions(depth - 1)))


EXPRESSIONS = expressions()
BOXES = 6
POINTS = 2


def _compile(expr: sympy.Expr) -> Program:
    """The program, or a hypothesis rejection when sympy turned the tree into something
    outside the whitelist (``zoo`` from 1/0, ``nan``, a symbolic exponent)."""
    assume(not expr.has(sympy.zoo, sympy.nan, sympy.I, sympy.oo, -sympy.oo))
    try:
        return Program([expr], list(SYMS))
    except ExpressionError:
        assume(False)
        raise  # unreachable


@settings(
    max_examples=200,
    deadline=None,
    suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow],
)
@given(expr=EXPRESSIONS, seed=st.integers(0, 2**32 - 1))
def test_program_contains_mpmath_evaluation(expr: sympy.Expr, seed: int) -> None:
    """``Program.evaluate`` over a batch of boxes contains the mpmath ``iv`` evaluation of the
    same tree over each box, and the exact value at random points of each box."""
    prog = _compile(expr)
    rng = np.random.default_rng(seed)
    examples: list[str] = []
    try:
        count = check_program(prog, expr, SYMS, rng, boxes=BOXES, points=POINTS, examples=examples)
    except UnsupportedExpression:
        assume(False)
        raise
    assert count == 0, "\n".join(examples)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(expr=EXPRESSIONS, seed=st.integers(0, 2**32 - 1))
def test_point_evaluator_is_near_interval_value(expr: sympy.Expr, seed: int) -> None:
    """``evaluate_point`` (plain floats, never for proofs) lands inside the interval result on
    point boxes whenever that result is narrow, i.e. the two evaluators compute the same
    function."""
    prog = _compile(expr)
    rng = np.random.default_rng(seed)
    xs = [rng.uniform(-2.0, 2.0, 8) for _ in SYMS]
    (iv,) = prog.evaluate([Interval(x, x.copy()) for x in xs])
    (pt,) = prog.evaluate_point(xs)
    narrow = np.isfinite(iv.lo) & np.isfinite(iv.hi) & (iv.hi - iv.lo <= 1e-6 * (1 + np.abs(iv.lo)))
    ok = (pt >= iv.lo - 1e-9 * (1 + np.abs(iv.lo))) & (pt <= iv.hi + 1e-9 * (1 + np.abs(iv.hi)))
    assert np.all(ok | ~narrow), f"{expr}: point {pt} vs [{iv.lo}, {iv.hi}]"


# ------------------------------------------------------------------ side conditions
kappa, d_e, delta, v_x, v_y, x = sympy.symbols("kappa d_e delta v_x v_y x", real=True)


def _proved(expr: sympy.Expr, inputs: list[sympy.Symbol], box: list[tuple[float, float]]) -> bool:
    prog = Program([expr], inputs)
    results = prove_side_conditions(prog, box)
    assert results, f"{expr} produced no side condition"
    return all(r.proved for r in results)


def test_frenet_divisor_proved_for_small_curvature() -> None:
    assert _proved(1 / (1 - kappa * d_e), [kappa, d_e], [(-0.01, 0.01), (-3.0, 3.0)])


def test_frenet_divisor_not_proved_for_large_curvature() -> None:
    """κ d_e reaches 1.2 on this box, so 1 − κ d_e vanishes: refused, with a witness box."""
    prog = Program([1 / (1 - kappa * d_e)], [kappa, d_e])
    (res,) = prove_side_conditions(prog, [(-0.4, 0.4), (-3.0, 3.0)])
    assert not res.proved and res.counterexample_box is not None
    assert res.condition.kind == "nonzero"


def test_tan_pole_side_condition() -> None:
    assert _proved(sympy.tan(delta), [delta], [(-0.5, 0.5)])
    assert not _proved(sympy.tan(delta), [delta], [(1.5, 1.6)])


def test_slip_angle_needs_nonzero_speed() -> None:
    expr = sympy.atan(v_y / v_x)
    assert not _proved(expr, [v_x, v_y], [(-1.0, 10.0), (-2.0, 2.0)])
    assert not _proved(expr, [v_x, v_y], [(0.0, 10.0), (-2.0, 2.0)])
    assert _proved(expr, [v_x, v_y], [(0.5, 10.0), (-2.0, 2.0)])


def test_sqrt_of_possibly_negative_not_proved() -> None:
    assert not _proved(sympy.sqrt(x - 1), [x], [(0.0, 3.0)])
    assert not _proved(sympy.sqrt(1 - x**2), [x], [(-1.5, 1.5)])
    assert _proved(sympy.sqrt(x - 1), [x], [(1.5, 3.0)])


def test_atan2_side_condition() -> None:
    expr = sympy.atan2(v_y, v_x)
    assert _proved(expr, [v_x, v_y], [(0.5, 2.0), (-1.0, 1.0)])
    assert not _proved(expr, [v_x, v_y], [(-2.0, -0.5), (-1.0, 1.0)])


def test_side_conditions_are_collected_from_nested_terms() -> None:
    prog = Program(
        [sympy.tan(delta) / (1 - kappa * d_e) + sympy.sqrt(v_x) + sympy.atan2(v_y, v_x)],
        [kappa, d_e, delta, v_x, v_y],
    )
    kinds = sorted(c.kind for c in prog.side_conditions)
    assert kinds == ["atan2_continuous", "no_tan_pole", "nonzero", "positive"]


@pytest.mark.parametrize(
    "expr",
    [x**x, sympy.Function("f")(x), sympy.gamma(x), x ** sympy.Rational(1, 3) * sympy.zoo],
)
def test_unsupported_expressions_are_refused(expr: sympy.Expr) -> None:
    with pytest.raises(ExpressionError):
        Program([expr], [x])


def test_unknown_symbol_is_refused() -> None:
    with pytest.raises(ExpressionError):
        Program([x + v_x], [x])
