"""The restricted expression language: what it accepts, what it refuses, and round trips."""

from __future__ import annotations

import random

import pytest
import sympy
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from abfcert.errors import ExpressionError
from abfcert.systems.language import MAX_DEPTH, MAX_TEXT_LENGTH, symbol
from abfcert.systems.models import DYNAMIC_EQUATIONS, KINEMATIC_EQUATIONS, get_model
from abfcert.systems.parser import parse_expression
from abfcert.systems.printer import to_text

NAMES = ("x", "y", "z", "a", "b")
FIELD = "system.equations.theta_e"


def parse(text: str) -> sympy.Expr:
    return parse_expression(text, NAMES, field=FIELD)


def refused(text: str) -> ExpressionError:
    with pytest.raises(ExpressionError) as info:
        parse(text)
    err = info.value
    assert err.field == FIELD
    assert FIELD in err.one_line()
    assert "\n" not in err.one_line()
    return err


# ---------------------------------------------------------------------------- accepted
@pytest.mark.parametrize("name", ["kinematic_bicycle", "dynamic_bicycle"])
def test_builtin_equations_parse(name: str) -> None:
    model = get_model(name)
    for state, text in model.equations.items():
        e = parse_expression(text, model.all_names, field=state)
        assert e.free_symbols <= {symbol(n) for n in model.all_names}
        assert state in model.states


def test_kinematic_equation_structure() -> None:
    names = ("d_e", "theta_e", "v", "a", "delta", "kappa", "L")
    e = parse_expression(KINEMATIC_EQUATIONS["theta_e"], names, field="f")
    v, delta, L, kappa, th, d = (symbol(n) for n in ("v", "delta", "L", "kappa", "theta_e", "d_e"))
    expected = v * sympy.tan(delta) / L - kappa * v * sympy.cos(th) / (1 - kappa * d)
    assert sympy.simplify(e - expected) == 0
    assert len(DYNAMIC_EQUATIONS) == 5


def test_symbols_are_real_and_shared() -> None:
    e = parse("x + y")
    assert e == symbol("x") + symbol("y")
    assert all(s.is_real for s in e.free_symbols)
    assert symbol("x") != sympy.Symbol("x")  # the assumption matters for equality


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("0.1", sympy.Rational(1, 10)),
        ("2.9", sympy.Rational(29, 10)),
        ("1e-3", sympy.Rational(1, 1000)),
        ("2e4", sympy.Integer(20000)),
        (".5", sympy.Rational(1, 2)),
        ("1_000.25", sympy.Rational(4001, 4)),
        ("0x10", sympy.Integer(16)),
        ("-3", sympy.Integer(-3)),
    ],
)
def test_numbers_are_exact_decimals(text: str, value: sympy.Rational) -> None:
    assert parse(text) == value


def test_decimal_is_not_the_binary_float() -> None:
    assert parse("0.1") != sympy.Rational(0.1)


def test_powers() -> None:
    x = symbol("x")
    assert parse("x**0.5") == sympy.sqrt(x)
    assert parse("x ** -2") == x**-2
    assert parse("x ** (+16)") == x**16
    assert parse("x**0") == 1
    assert parse("-x**2") == -(x**2)


def test_functions() -> None:
    x, y = symbol("x"), symbol("y")
    assert parse("atan2(y, x)") == sympy.atan2(y, x)
    assert parse("min(x, y, 1)") == sympy.Min(x, y, 1)
    assert parse("max(x, y)") == sympy.Max(x, y)
    assert parse("abs(x) + tanh(y) + exp(x) + sqrt(y)") == (
        sympy.Abs(x) + sympy.tanh(y) + sympy.exp(x) + sympy.sqrt(y)
    )
    assert parse("sin(pi/2) + cos(0)") == 2


def test_long_sums_are_one_level() -> None:
    text = "-".join(f"{i}*x" for i in range(500))
    assert len(text) <= MAX_TEXT_LENGTH
    assert parse(text) == (0 - sum(range(1, 500))) * symbol("x")
    text = "*".join(["x"] * 16) + "/" + "/".join(["y"] * 16)
    assert parse(text) == symbol("x") ** 16 / symbol("y") ** 16


def test_whitespace_and_comments() -> None:
    assert parse("  x + y  # lateral\n") == symbol("x") + symbol("y")


# ---------------------------------------------------------------------------- refused
@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("__import__('os')", "not an allowed function"),
        ("x.__class__", "attribute"),
        ("a[0]", "subscript"),
        ("lambda: 1", "lambda"),
        ("1 if a else 2", "conditional"),
        ("a < b", "comparison"),
        ("a and b", "boolean"),
        ("sin(x, y)", "takes 1 argument"),
        ("atan2(x)", "takes 2 argument"),
        ("min(x)", "2 to 8 arguments"),
        ("max(" + ", ".join(["x"] * 9) + ")", "2 to 8 arguments"),
        (" + ".join(["max(x, y, z, a, b, 1, 2, 3)"] * 5), "more than 32 min/max"),
        ("x ** y", "exponent"),
        ("x ** 17", "exponent"),
        ("x ** 2.0", "exponent"),
        ("x ** -0.5", "exponent"),
        ("x ** (1 + 1)", "exponent"),
        ("w + 1", "unknown name 'w'"),
        ("log(x)", "not an allowed function"),
        ("x(1)", "a name, not a function"),
        ("sin + 1", "without arguments"),
        ("sin(x=1)", "keyword"),
        ("sin(*a)", "starred"),
        ("x % 2", "operator %"),
        ("x // 2", "operator //"),
        ("~x", "operator ~"),
        ("not x", "operator not"),
        ("True", "bool literal"),
        ("1j", "complex literal"),
        ("'x'", "str literal"),
        ("None", "NoneType literal"),
        ("[x]", "List"),
        ("(x, y)", "Tuple"),
        ("f'{x}'", "f-string"),
        ("(x := 1)", "assignment"),
        ("x +", "syntax error"),
        ("x = 1", "syntax error"),
        ("", "empty"),
        ("1/0", "infinite or undefined"),
        ("x/(y - y)", "infinite or undefined"),
        ("(1/0)**0", "infinite or undefined"),
        ("sqrt(-1)", "not real"),
        ("(-2)**0.5", "not real"),
        ("atan2(0, 0)", "undefined"),
        ("tan(pi/2)", "infinite or undefined"),
        ("1e999", "exponent is out of range"),
        ("1e-999", "exponent is out of range"),
        ("1" + "0" * 400, "too large"),
        ("((2**16)**16)**16", "too large"),
        ("((x**16)**16)", "out of range"),
        ("x\0", "null bytes"),
    ],
)
def test_refused(text: str, fragment: str) -> None:
    err = refused(text)
    assert fragment in err.one_line(), err.one_line()


def test_huge_text_refused() -> None:
    err = refused("x + " * 1000 + "x")
    assert "characters" in err.one_line()


def test_deep_nesting_refused_without_recursion_error() -> None:
    assert parse("sin(" * (MAX_DEPTH - 1) + "x" + ")" * (MAX_DEPTH - 1)) is not None
    err = refused("sin(" * MAX_DEPTH + "x" + ")" * MAX_DEPTH)
    assert "nests" in err.one_line()
    err = refused("-" * 3000 + "x")
    assert "nest" in err.one_line()
    refused("(" * 1500 + "x" + ")" * 1500)  # the Python parser's own limit
    refused("x" + "**2" * 1000)


def test_reserved_and_invalid_names() -> None:
    for names in (("pi",), ("sin",), ("1x",), ("lambda",)):
        with pytest.raises(ExpressionError):
            parse_expression("1", names, field=FIELD)


def test_not_a_string() -> None:
    with pytest.raises(ExpressionError):
        parse_expression(3, NAMES, field=FIELD)  # type: ignore[arg-type]


# ---------------------------------------------------------------------------- printer
def test_to_text_floats_are_exact() -> None:
    x = symbol("x")
    text = to_text(sympy.Float(0.1, 53) * x)
    assert text.startswith("0.1000000000000000055511151231257827021181583404541015625")
    assert parse(text) == sympy.Rational(0.1) * x
    assert (
        to_text(sympy.Float(-2.9, 53)) == "-2.899999999999999911182158029987476766109466552734375"
    )
    assert parse(to_text(sympy.Float(5e-324, 53))) == sympy.Rational(5e-324)


def test_to_text_large_powers_are_split() -> None:
    x = symbol("x")
    e = parse("(x**16)**4 + 1/(x**8)**3")
    assert e == x**64 + x**-24
    assert parse(to_text(e)) == e


@pytest.mark.parametrize("name", ["kinematic_bicycle", "dynamic_bicycle"])
def test_substituted_builtins_round_trip(name: str) -> None:
    model = get_model(name)
    for e in (*model.derivative_exprs(), *model.substituted_exprs()):
        assert parse_expression(to_text(e), model.all_names, field="f") == e


def test_to_text_refuses_outside_language() -> None:
    for e in (sympy.log(symbol("x")), sympy.I, sympy.zoo, symbol("x") ** sympy.Rational(1, 3)):
        with pytest.raises(ExpressionError):
            to_text(e)


_LEAVES = st.one_of(
    st.sampled_from(["x", "y", "z", "pi"]),
    st.integers(0, 40).map(str),
    st.sampled_from(["0.5", "2.9", "1e-3", "3.25e2", "0.1", "7."]),
)


def _extend(children: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    binop = st.tuples(children, st.sampled_from(["+", "-", "*", "/"]), children)
    power = st.tuples(children, st.sampled_from(["2", "3", "-1", "-2", "0.5", "5"]))
    call1 = st.tuples(
        st.sampled_from(["sin", "cos", "tan", "atan", "exp", "sqrt", "tanh", "abs"]), children
    )
    many = st.tuples(st.sampled_from(["min", "max"]), st.lists(children, min_size=2, max_size=3))
    return st.one_of(
        binop.map(lambda t: f"({t[0]} {t[1]} {t[2]})"),
        power.map(lambda t: f"({t[0]})**{t[1]}"),
        children.map(lambda c: f"-({c})"),
        call1.map(lambda t: f"{t[0]}({t[1]})"),
        st.tuples(children, children).map(lambda t: f"atan2({t[0]}, {t[1]})"),
        many.map(lambda t: f"{t[0]}({', '.join(t[1])})"),
    )


EXPRESSIONS = st.recursive(_LEAVES, _extend, max_leaves=10)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(EXPRESSIONS)
@example("-(max(min(pi, (y + 1)), min(0, (y + 1))))")  # found by CI: lazy Min/Max evaluation
def test_round_trip(text: str) -> None:
    try:
        e = parse(text)
    except ExpressionError:
        assume(False)
        raise
    rendered = to_text(e)
    back = parse(rendered)
    if back != e:
        # sympy evaluates Min/Max with numeric arguments lazily: re-parsing may simplify what
        # the first parse kept (max(0, pi) → pi). The text must still mean the same function,
        # and one more round trip must be a fixed point.
        assert _same_function(back, e), (text, rendered)
        rendered = to_text(back)
        back = parse(rendered)
    assert to_text(back) == rendered


def _same_function(a: sympy.Expr, b: sympy.Expr) -> bool:
    names = sorted(a.free_symbols | b.free_symbols, key=str)
    rng = random.Random(0)
    for _ in range(50):
        point = {s: sympy.Rational(rng.randint(-300, 300), 97) for s in names}
        va, vb = complex(a.subs(point).evalf(30)), complex(b.subs(point).evalf(30))
        if abs(va - vb) > 1e-12 * (1 + abs(va)):
            return False
    return True
