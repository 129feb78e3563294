"""Crafted catastrophic cancellations: plain float evaluation at a point misses the exact
value, while the interval evaluation at the same point encloses it."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
import sympy

from abfcert.interval import Interval, Program
from tests.reference import encloses, ends, iv_eval_sympy

x, y, z = sympy.symbols("x y z", real=True)

CASES = [
    pytest.param(
        # x² = 2⁵⁴ + 2²⁸ + 1 needs 55 bits: it rounds to y·z, so the float difference is 0
        x**2 - y * z,
        {x: 2.0**27 + 1, y: 2.0**27, z: 2.0**27 + 2},
        id="square-minus-product",
    ),
    pytest.param(
        # (10¹⁶ + 1) rounds back to 10¹⁶; built unevaluated so sympy keeps the order
        sympy.Add(sympy.Add(x, y, evaluate=False), -x, evaluate=False),
        {x: 1e16, y: 1.0},
        id="absorbed-summand",
    ),
    pytest.param(
        # cos(10⁻⁸) = 1 − 5·10⁻¹⁷ rounds to 1.0: the float result is 0, the truth is ≈ −5e-17
        sympy.cos(x) - 1,
        {x: 1e-8},
        id="cos-minus-one",
    ),
    pytest.param(
        # x·y − x·z with y, z one ulp apart near 1 and x huge: both products round
        x * y - x * z,
        {x: 3.0 * 2.0**60 + 1.0 * 2.0**8, y: 1.0 + 2.0**-52, z: 1.0},
        id="products-one-ulp-apart",
    ),
]


@pytest.mark.parametrize(("expr", "point"), CASES)
def test_interval_encloses_what_float_evaluation_misses(
    expr: sympy.Expr, point: dict[sympy.Symbol, float]
) -> None:
    syms = sorted(point, key=str)
    prog = Program([expr], syms)
    (fl,) = prog.evaluate_point([np.array([point[s]]) for s in syms])
    (iv,) = prog.evaluate([Interval.point(np.array([point[s]])) for s in syms])
    exact = iv_eval_sympy(expr, {s: (point[s], point[s]) for s in syms})
    assert exact is not None
    ex_lo, ex_hi = ends(exact)
    float_value = float(fl[0])
    # the plain float result lies outside an enclosure of the exact value ...
    assert float_value < ex_lo or float_value > ex_hi, (float_value, ex_lo, ex_hi)
    # ... while the interval evaluation at the same point encloses it
    assert encloses(float(iv.lo[0]), float(iv.hi[0]), (ex_lo, ex_hi))


def test_square_minus_product_exactly() -> None:
    """The first case once more in exact rationals: the true value is exactly 1."""
    a, b, c = Fraction(2**27 + 1), Fraction(2**27), Fraction(2**27 + 2)
    assert a * a - b * c == 1
    prog = Program([x**2 - y * z], [x, y, z])
    (iv,) = prog.evaluate([Interval.point(np.array([float(v)])) for v in (a, b, c)])
    (fl,) = prog.evaluate_point([np.array([float(v)]) for v in (a, b, c)])
    assert float(fl[0]) == 0.0
    assert Fraction(float(iv.lo[0])) <= 1 <= Fraction(float(iv.hi[0]))
