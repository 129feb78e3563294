"""Containment of the elementary interval functions against mpmath references."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from abfcert.interval import elementary as el
from abfcert.interval.core import Interval
from tests.reference import MP

from .containment import check_binary, check_unary, count_loose
from .samples import F64, interval_batch, pi_multiples

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")  # overflow is tested on purpose

SEEDS = st.integers(0, 2**32 - 1)
BATCH = 40

_HALF_PI_KS = [*range(-9, 10), 10**3 + 1, -(10**4) - 3, 10**6 + 7, 2 * 10**8 + 1]
"""Multiples of π/2: extrema and zeros of sin and cos, poles and zeros of tan."""

_FAR_KS = [3 * 10**7 + 11, 4 * 10**9 + 1, 10**10 + 3, 2 * 10**11 + 5, 6 * 10**11 + 1]
"""Large multiples, where the float estimate of the phase is off by about an ulp of x."""

SPECIALS: dict[str, list[float]] = {
    "exp": [0.0, 709.782712893384, -745.1332191019412, -708.3964185322641, 1e-300],
    "log": [1.0, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, math.e],
    "sqrt": [0.0, 5e-324, 1.0, 4.0, 2.0, 1e300],
    "sin": pi_multiples(_HALF_PI_KS) + pi_multiples(_FAR_KS),
    "cos": pi_multiples(_HALF_PI_KS) + pi_multiples(_FAR_KS),
    "tan": pi_multiples(_HALF_PI_KS) + pi_multiples(_FAR_KS),
    "atan": [0.0, 1.0, -1.0, 1e8, -1e16, 1e300, 5e-324],
    "tanh": [0.0, 19.06, -19.06, 20.0, 1e-8, -1e-300],
    "sigmoid": [0.0, 36.7, -36.7, 709.0, -745.0, 1e-10],
    "softplus": [0.0, 36.7, -36.7, -709.0, -745.0, 800.0, 1e-10],
    "relu": [0.0, -0.0],
    "abs": [0.0, -0.0],
}
SCALES = {"exp": 50.0, "sigmoid": 40.0, "softplus": 40.0, "tan": 6.0, "sin": 8.0, "cos": 8.0}
POSITIVE = {"log", "sqrt"}


def _positive_mostly(rng: np.random.Generator, lo: F64, hi: F64) -> tuple[F64, F64]:
    """Map 80 % of the intervals into the domain ``x ≥ 0`` (the rest may stick out below 0)."""
    a, b = np.abs(lo), np.abs(hi)
    straddle = (lo < 0) & (hi > 0)
    p_lo = np.where(straddle, 0.0, np.minimum(a, b))
    p_hi = np.where(straddle, np.maximum(a, b), np.maximum(a, b))
    keep = rng.uniform(size=lo.size) < 0.2
    return np.where(keep, lo, p_lo), np.where(keep, hi, p_hi)


def unary_batch(name: str, rng: np.random.Generator, n: int = BATCH) -> tuple[F64, F64]:
    lo, hi = interval_batch(rng, n, scale=SCALES.get(name, 10.0), specials=SPECIALS[name])
    if name in POSITIVE:
        lo, hi = _positive_mostly(rng, lo, hi)
    return lo, hi


def _assert_sound(count: int, examples: list[str]) -> None:
    assert count == 0, "\n".join(examples)


@pytest.mark.parametrize("name", sorted(SPECIALS))
@settings(max_examples=12, deadline=None)
@given(seed=SEEDS)
def test_unary_contains_reference(name: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    examples: list[str] = []
    _assert_sound(check_unary(name, *unary_batch(name, rng), rng, examples=examples), examples)


any_float = st.floats(allow_nan=False, allow_infinity=False)


@pytest.mark.parametrize("name", sorted(SPECIALS))
@settings(max_examples=60, deadline=None)
@given(a=any_float, b=any_float)
def test_unary_edge_floats(name: str, a: float, b: float) -> None:
    """Hypothesis' float edge cases over the whole float range, one interval at a time."""
    rng = np.random.default_rng(0)
    lo, hi = np.array([min(a, b)]), np.array([max(a, b)])
    examples: list[str] = []
    _assert_sound(check_unary(name, lo, hi, rng, points=1, examples=examples), examples)


def _one_ulp_around(xs: list[float]) -> tuple[F64, F64]:
    """``[pred(c), c]`` and ``[c, succ(c)]`` for each float c: one of the two contains the
    real number that c approximates."""
    c = np.array(xs)
    return (
        np.concatenate([np.nextafter(c, -np.inf), c]),
        np.concatenate([c, np.nextafter(c, np.inf)]),
    )


@pytest.mark.parametrize(
    ("name", "offset", "step"),
    [
        ("sin", 0.5, 2.0),
        ("sin", -0.5, 2.0),
        ("cos", 0.0, 2.0),
        ("cos", 1.0, 2.0),
        ("tan", 0.5, 1.0),
        ("sin", 0.0, 1.0),
        ("cos", 0.5, 1.0),
    ],
)
@settings(max_examples=6, deadline=None)
@given(seed=SEEDS)
def test_periodic_one_ulp_from_extrema_and_poles(
    name: str, offset: float, step: float, seed: int
) -> None:
    """Intervals one ulp wide around the float nearest to an extremum, pole or zero
    ``(offset + k·step)·π``, for k up to 10¹¹ (|x| up to about 6·10¹¹)."""
    rng = np.random.default_rng(seed)
    ks = [int(k) for k in 10.0 ** rng.uniform(0, 11, 30)]
    lo, hi = _one_ulp_around(pi_multiples(ks, offset, step))
    examples: list[str] = []
    _assert_sound(check_unary(name, lo, hi, rng, points=0, examples=examples), examples)


def test_tan_interval_containing_pole_is_entire() -> None:
    c = pi_multiples([1, -1, 3, 2001, 2 * 10**8 + 1], 0.0, 0.5)
    lo, hi = _one_ulp_around(c)
    wide_lo, wide_hi = np.array([1.5, -1.6, 4.0]), np.array([1.6, -1.5, 5.0])
    t = el.tan(Interval(np.concatenate([lo, wide_lo]), np.concatenate([hi, wide_hi])))
    true_pole = [
        bool(MP.mpf(a) < p < MP.mpf(b))
        for a, b, p in zip(
            np.concatenate([lo, wide_lo]),
            np.concatenate([hi, wide_hi]),
            [MP.pi * (k + MP.mpf(0.5)) for k in [0, -1, 1, 1000, 10**8] * 2 + [0, -1, 1]],
            strict=True,
        )
    ]
    for has_pole, t_lo, t_hi in zip(true_pole, t.lo, t.hi, strict=True):
        if has_pole:
            assert t_lo == -math.inf and t_hi == math.inf
    assert sum(true_pole) >= 8


@pytest.mark.parametrize("name", sorted(SPECIALS))
def test_bounds_are_tight_away_from_singularities(name: str) -> None:
    """Sound is not enough: moderate inputs give bounds within ~1e-9 relative of the truth
    (so a function returning the entire line would fail here)."""
    rng = np.random.default_rng(7)
    lo, hi = interval_batch(rng, 60, scale=1.2, kinds=("grid", "tiny", "point"))
    if name in POSITIVE:
        lo, hi = np.abs(lo) + 0.01, np.abs(hi) + 0.01
        lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
    assert count_loose(name, lo, hi) == 0


def _quadrant_boxes(rng: np.random.Generator, n: int) -> tuple[F64, F64, F64, F64]:
    """Boxes for atan2(y, x): inside each quadrant, straddling an axis, touching or crossing
    the cut {x ≤ 0, y = 0} (with either zero sign), around the origin, and points."""
    mag = 10.0 ** rng.uniform(-3, 3, (4, n))
    sx = rng.choice([-1.0, 1.0], n)
    sy = rng.choice([-1.0, 1.0], n)
    w = 10.0 ** rng.uniform(-15, 0, (2, n))
    x_lo = sx * mag[0]
    y_lo = sy * mag[1]
    x_hi, y_hi = x_lo + w[0] * mag[0], y_lo + w[1] * mag[1]
    form = rng.integers(0, 9, n)
    neg_x_lo = -mag[2]
    neg_x_hi = -mag[2] + w[0] * mag[2] * 0.5
    tiny = 10.0 ** rng.uniform(-300, -5, n)
    y_forms = {
        1: (-mag[3], mag[1]),  # straddles y = 0
        2: (np.full(n, -0.0), mag[1]),  # touches the cut from above
        3: (-mag[1], np.zeros(n)),  # touches the cut from below
        4: (np.full(n, -0.0), np.full(n, -0.0)),  # on the cut, negative zero
        5: (np.zeros(n), np.zeros(n)),  # on the cut, positive zero
        6: (tiny, 2 * tiny),  # just above the cut
        7: (-2 * tiny, -tiny),  # just below the cut
    }
    for f, (a, b) in y_forms.items():
        m = form == f
        y_lo, y_hi = np.where(m, a, y_lo), np.where(m, b, y_hi)
        x_lo = np.where(m, neg_x_lo, x_lo)
        x_hi = np.where(m, neg_x_hi, x_hi)
    origin = form == 8
    x_lo, x_hi = np.where(origin, -mag[2], x_lo), np.where(origin, mag[0], x_hi)
    y_lo, y_hi = np.where(origin, -mag[3], y_lo), np.where(origin, mag[1], y_hi)
    # a share of the forms with x > 0 too (the continuous region around angle 0)
    flip = (rng.uniform(size=n) < 0.15) & (form >= 1) & (form <= 7)
    x_lo, x_hi = np.where(flip, -x_hi, x_lo), np.where(flip, -x_lo, x_hi)
    return y_lo, np.maximum(y_lo, y_hi), x_lo, np.maximum(x_lo, x_hi)


@settings(max_examples=30, deadline=None)
@given(seed=SEEDS)
def test_atan2_all_quadrants_and_the_cut(seed: int) -> None:
    rng = np.random.default_rng(seed)
    examples: list[str] = []
    count = check_binary("atan2", *_quadrant_boxes(rng, BATCH), rng, examples=examples)
    _assert_sound(count, examples)


@settings(max_examples=20, deadline=None)
@given(seed=SEEDS)
def test_atan2_general_boxes(seed: int) -> None:
    rng = np.random.default_rng(seed)
    y = interval_batch(rng, BATCH, scale=5.0)
    x = interval_batch(rng, BATCH, scale=5.0)
    examples: list[str] = []
    _assert_sound(check_binary("atan2", *y, *x, rng, examples=examples), examples)


@pytest.mark.parametrize("op", ["min", "max"])
@settings(max_examples=15, deadline=None)
@given(seed=SEEDS)
def test_minimum_maximum(op: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    examples: list[str] = []
    a, b = interval_batch(rng, BATCH), interval_batch(rng, BATCH)
    _assert_sound(check_binary(op, *a, *b, rng, examples=examples), examples)


def test_pi_interval_encloses_pi() -> None:
    p = el.pi((3,))
    assert np.all(p.lo < MP.pi) and np.all(MP.pi < p.hi)


@pytest.mark.parametrize("name", ["sqrt", "log"])
def test_domain_entirely_outside_gives_entire(name: str) -> None:
    """Documented: an input entirely outside the domain gives the entire line."""
    fn = el.sqrt if name == "sqrt" else el.log
    r = fn(Interval.of([-2.0, -1e-300], [-1.0, -1e-300]))
    assert np.all(r.lo == -math.inf) and np.all(r.hi == math.inf)
