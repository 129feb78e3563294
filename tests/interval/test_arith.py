"""Containment of the outward-rounded basic operations against exact rational arithmetic."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from abfcert.interval import core
from abfcert.interval.core import Interval
from abfcert.interval.rounding import HALF_PI_HI, HALF_PI_LO, PI_HI, PI_LO, U, gamma
from tests.reference import MP

from .containment import check_binary, check_pow
from .samples import interval_batch

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")  # overflow is tested on purpose

SEEDS = st.integers(0, 2**32 - 1)
BATCH = 48
EXTREMES = [1e300, -1e300, 1.7e308, -1.7e308, 1e-300, -1e-300, 5e-324, 2.2250738585072014e-308]
"""Overflow, underflow and subnormal territory for the exact operations."""


def _batch(rng: np.random.Generator, n: int = BATCH) -> tuple[np.ndarray, np.ndarray]:
    return interval_batch(rng, n, scale=10.0, specials=EXTREMES)


def _assert_sound(count: int, examples: list[str]) -> None:
    assert count == 0, "\n".join(examples)


@pytest.mark.parametrize("op", ["add", "sub", "mul", "div", "min", "max"])
@settings(max_examples=25, deadline=None)
@given(seed=SEEDS)
def test_binary_contains_exact_range(op: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    examples: list[str] = []
    _assert_sound(check_binary(op, *_batch(rng), *_batch(rng), rng, examples=examples), examples)


finite = st.floats(allow_nan=False, allow_infinity=False)


@pytest.mark.parametrize("op", ["add", "sub", "mul", "div"])
@settings(max_examples=150, deadline=None)
@given(a=st.tuples(finite, finite), b=st.tuples(finite, finite))
def test_binary_edge_floats(op: str, a: tuple[float, float], b: tuple[float, float]) -> None:
    """Hypothesis' own float edge cases (subnormals, ±0, the largest floats, ulp neighbours)."""
    rng = np.random.default_rng(0)
    a_lo, a_hi = np.array([min(a)]), np.array([max(a)])
    b_lo, b_hi = np.array([min(b)]), np.array([max(b)])
    examples: list[str] = []
    _assert_sound(check_binary(op, a_lo, a_hi, b_lo, b_hi, rng, examples=examples), examples)


@pytest.mark.parametrize("n", range(-5, 10))
@settings(max_examples=12, deadline=None)
@given(seed=SEEDS)
def test_pow_int_contains_exact_range(n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    examples: list[str] = []
    _assert_sound(check_pow(n, *_batch(rng), rng, examples=examples), examples)


@settings(max_examples=25, deadline=None)
@given(seed=SEEDS)
def test_square_contains_exact_range(seed: int) -> None:
    rng = np.random.default_rng(seed)
    examples: list[str] = []
    count = check_pow(2, *_batch(rng), rng, examples=examples, fast_fn=core.square)
    _assert_sound(count, examples)


def _divisors_containing_zero(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    w1 = 10.0 ** rng.uniform(-300, 3, n)
    w2 = 10.0 ** rng.uniform(-300, 3, n)
    form = rng.integers(0, 6, n)
    lo = np.select(
        [form == 0, form == 1, form == 2, form == 3],
        [-w1, np.zeros(n), -w1, np.full(n, -0.0)],
        default=np.zeros(n),
    )
    hi = np.select(
        [form == 0, form == 1, form == 2, form == 3],
        [w2, w2, np.full(n, -0.0), w2],
        default=np.zeros(n),
    )
    return lo, hi


@settings(max_examples=25, deadline=None)
@given(seed=SEEDS)
def test_division_by_interval_containing_zero(seed: int) -> None:
    """The documented rule: a divisor containing 0 gives the entire line (and encloses)."""
    rng = np.random.default_rng(seed)
    a_lo, a_hi = _batch(rng)
    b_lo, b_hi = _divisors_containing_zero(rng, BATCH)
    q = core.div(Interval(a_lo, a_hi), Interval(b_lo, b_hi))
    assert np.all(q.lo == -math.inf) and np.all(q.hi == math.inf)
    examples: list[str] = []
    _assert_sound(check_binary("div", a_lo, a_hi, b_lo, b_hi, rng, examples=examples), examples)


@pytest.mark.parametrize(
    "q",
    [
        Fraction(1, 3),
        Fraction(-2, 7),
        Fraction(1, 10),
        Fraction(2**53 + 1),
        Fraction(-1, 3 * 2**1070),
        Fraction(7, 2**1080),
        Fraction(0),
        Fraction(3, 4),
    ],
)
def test_exact_constant_encloses(q: Fraction) -> None:
    iv = Interval.exact(q)
    lo, hi = float(iv.lo), float(iv.hi)
    assert Fraction(lo) <= q <= Fraction(hi)
    # tight: at most one ulp apart, and a representable constant is a point
    assert hi <= math.nextafter(lo, math.inf)
    if Fraction(float(q)) == q:
        assert lo == hi


@pytest.mark.parametrize("q", [Fraction(10**400), Fraction(-(10**400)), Fraction(10**400, 3)])
def test_exact_constant_beyond_float_range(q: Fraction) -> None:
    """A rational beyond the largest float still gets an enclosure (not an exception)."""
    iv = Interval.exact(q)
    lo, hi = float(iv.lo), float(iv.hi)
    assert not math.isnan(lo) and not math.isnan(hi)
    assert (
        (math.isinf(hi) and Fraction(lo) <= q) if q > 0 else (math.isinf(lo) and q <= Fraction(hi))
    )


def test_pi_constants_enclose_pi() -> None:
    pi = MP.pi
    assert PI_LO < pi < PI_HI and math.nextafter(PI_LO, math.inf) == PI_HI
    assert HALF_PI_LO < pi / 2 < HALF_PI_HI


@pytest.mark.parametrize("n", [1, 2, 3, 10, 256, 4096, 10**6, 2**40])
def test_gamma_bounds_gamma_n(n: int) -> None:
    """``gamma(n) ≥ n u / (1 − n u)`` exactly."""
    u = Fraction(U)
    assert Fraction(gamma(n)) >= n * u / (1 - n * u)


def test_operators_match_functions() -> None:
    a = Interval.of([0.1, -3.0], [0.2, 5.0])
    b = Interval.of([1.0 / 3.0, 2.0], [0.5, 2.5])
    for got, want in [
        (a + b, core.add(a, b)),
        (a - b, core.sub(a, b)),
        (a * b, core.mul(a, b)),
        (a / b, core.div(a, b)),
        (a**3, core.pow_int(a, 3)),
    ]:
        assert np.array_equal(got.lo, want.lo) and np.array_equal(got.hi, want.hi)
    neg = -a
    assert np.array_equal(neg.lo, -a.hi) and np.array_equal(neg.hi, -a.lo)
    third = 1 + a  # a Python number becomes an exact constant interval
    assert np.all(third.lo <= 1.1) and np.all(third.hi >= 1.2)


def test_hull_and_intersect_are_exact() -> None:
    a = Interval.of([0.0, -1.0], [2.0, 1.0])
    b = Interval.of([1.0, 2.0], [3.0, 4.0])
    h = core.hull(a, b)
    i = core.intersect(a, b)
    assert h.lo.tolist() == [0.0, -1.0] and h.hi.tolist() == [3.0, 4.0]
    assert i.lo.tolist() == [1.0, 2.0] and i.hi.tolist() == [2.0, 1.0]  # second one empty
