"""Sanity of the reference module itself: its enclosures contain high-precision point values,
are tight (a loose reference would make the containment tests fail spuriously), and agree
with mpmath's own interval functions where those are valid."""

from __future__ import annotations

from collections.abc import Callable
from fractions import Fraction

import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.reference import (
    IV,
    MP,
    ends,
    exact_pow_range,
    exact_range,
    iv_of,
    r_atan2,
    ref_box,
    ref_interval,
    ref_point,
)

from .samples import interval_batch, pi_multiples, points_inside

FUNCTIONS = ["exp", "log", "sqrt", "sin", "cos", "tan", "atan", "tanh", "sigmoid", "softplus"]
_REL = MP.mpf(2) ** -100


def _close(a: mpmath.mpf, b: mpmath.mpf) -> bool:
    return bool(abs(a - b) <= _REL * max(abs(a), abs(b)) + MP.mpf(2) ** -1100)


@pytest.mark.parametrize("name", FUNCTIONS)
@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_point_enclosures_are_tight_and_contain_the_value(name: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    specials = [*pi_multiples(range(-6, 7)), 1e-300, 5e-324, 30.0, -30.0, 700.0]
    lo, _ = interval_batch(rng, 40, scale=20.0, specials=specials)
    if name in ("log", "sqrt"):
        lo = np.abs(lo) + 5e-324
    for x in lo.tolist():
        enc = ref_interval(name, x, x)
        v = ref_point(name, x)
        assert enc is not None and v is not None
        assert enc[0] <= v <= enc[1], (name, x)
        if abs(x) < 2.0**60 and abs(x) < 1e4:
            assert _close(enc[0], enc[1]), (name, x, enc)


@pytest.mark.parametrize(("name", "iv_fn"), [("sin", IV.sin), ("cos", IV.cos), ("tan", IV.tan)])
@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_periodic_references_within_mpmath_iv(name: str, iv_fn: object, seed: int) -> None:
    """mpmath's own (looser) range functions must contain ours, and every sampled point value
    must lie in ours."""
    rng = np.random.default_rng(seed)
    lo, hi = interval_batch(rng, 30, scale=8.0, specials=pi_multiples(range(-8, 9)))
    pts = points_inside(rng, lo, hi, 3)
    for i in range(lo.size):
        ours = ref_interval(name, float(lo[i]), float(hi[i]))
        theirs = iv_fn(iv_of(float(lo[i]), float(hi[i])))  # type: ignore[operator]
        assert ours is not None
        # ours carries a 2⁻¹⁰⁵ safety margin that mpmath's own bounds lack
        t_lo, t_hi = (MP.make_mpf(v) for v in theirs._mpi_)
        assert t_lo - _REL * abs(t_lo) <= ours[0] and ours[1] <= t_hi + _REL * abs(t_hi)
        for p in pts[i].tolist():
            v = ref_point(name, p)
            assert ours[0] <= v <= ours[1]


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_atan2_reference_agrees_with_mpmath_off_the_cut(seed: int) -> None:
    rng = np.random.default_rng(seed)
    y = interval_batch(rng, 30, scale=3.0)
    x = interval_batch(rng, 30, scale=3.0)
    for i in range(30):
        yy, xx = (float(y[0][i]), float(y[1][i])), (float(x[0][i]), float(x[1][i]))
        ours = r_atan2(iv_of(*yy), iv_of(*xx))
        if xx[0] <= 0 and yy[0] <= 0 <= yy[1]:
            assert ends(ours)[0] <= -MP.pi and MP.pi <= ends(ours)[1]
            continue
        theirs = IV.atan2(iv_of(*yy), iv_of(*xx))
        (o_lo, o_hi), (t_lo, t_hi) = ends(ours), ends(theirs)
        assert _close(o_lo, t_lo) and _close(o_hi, t_hi) and o_lo <= t_lo and t_hi <= o_hi
        corner = ref_point("atan2", yy[1], xx[0])
        assert o_lo <= corner <= o_hi


@pytest.mark.parametrize("op", ["add", "sub", "mul", "div", "min", "max"])
@settings(max_examples=30, deadline=None)
@given(
    a=st.tuples(st.integers(-20, 20), st.integers(0, 20)),
    b=st.tuples(st.integers(-20, 20), st.integers(0, 20)),
)
def test_exact_range_brute_force(op: str, a: tuple[int, int], b: tuple[int, int]) -> None:
    """Ranges over small integer grids (divided by 4), checked by enumeration."""
    ia = (a[0] / 4, (a[0] + a[1]) / 4)
    ib = (b[0] / 4, (b[0] + b[1]) / 4)
    grid_a = [Fraction(a[0] + k, 4) for k in range(a[1] + 1)]
    grid_b = [Fraction(b[0] + k, 4) for k in range(b[1] + 1)]
    fns: dict[str, Callable[[Fraction, Fraction], Fraction]] = {
        "add": lambda s, t: s + t,
        "sub": lambda s, t: s - t,
        "mul": lambda s, t: s * t,
        "div": lambda s, t: s / t,
        "min": min,
        "max": max,
    }
    values = [fns[op](s, t) for s in grid_a for t in grid_b if not (op == "div" and t == 0)]
    r = exact_range(op, ia, ib)
    if not values:
        assert r is None
        return
    assert r is not None
    assert r[0] <= min(values) and max(values) <= r[1]
    if op != "div" or ib[0] > 0 or ib[1] < 0:
        assert r[0] == min(values) and r[1] == max(values)  # attained at corners: tight


@pytest.mark.parametrize("n", range(-5, 10))
def test_exact_pow_range_brute_force(n: int) -> None:
    for a0, w in [(-3, 5), (0, 3), (-4, 2), (1, 3), (-2, 4), (0, 0)]:
        grid = [Fraction(a0 + k, 2) for k in range(w + 1)]
        values = [g**n for g in grid if not (n < 0 and g == 0)]
        r = exact_pow_range((a0 / 2, (a0 + w) / 2), n)
        if not values:
            assert r is None
            continue
        assert r is not None and r[0] <= min(values) and max(values) <= r[1]


def test_reference_edge_cases() -> None:
    assert ref_interval("sqrt", -2.0, -1.0) is None
    assert ref_interval("log", -2.0, 0.0) is None
    lo, hi = ref_interval("log", -1.0, 1.0)  # type: ignore[misc]
    assert lo == -mpmath.inf and hi == 0
    assert ref_box("div", (1.0, 2.0), (0.0, 0.0)) is None
    lo, hi = ref_interval("tan", 1.5, 1.6)  # type: ignore[misc]
    assert lo == -mpmath.inf and hi == mpmath.inf
    lo, hi = ref_interval("sin", 1.0, 2.0)  # type: ignore[misc]
    assert hi == 1 and lo <= ref_point("sin", 1.0) and _close(lo, ref_point("sin", 1.0))
    lo, hi = ref_interval("tanh", 1e-300, 1e-300)  # type: ignore[misc]
    assert _close(lo, MP.mpf(1e-300)) and hi <= MP.mpf(1e-300)
    lo, hi = ref_interval("softplus", -1e6, -1e6)  # type: ignore[misc]
    assert lo == 0 and hi > 0


def test_pi_bounds_used_by_the_reference_enclose_pi() -> None:
    from tests import reference as ref

    wide = mpmath.MPContext()
    wide.prec = 600
    pi = wide.pi
    lo, hi = ref.ends(IV.pi)
    assert lo < pi < hi
    assert wide.make_mpf(ref._PI_LO) < pi < wide.make_mpf(ref._PI_HI)
