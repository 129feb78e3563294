"""Containment of the activations' interval σ, σ′, σ″, σ‴ and the fast tanh paths
(``Activation.centre`` / ``Activation.box``, i.e. ``_tanh_centre`` and ``_tanh_box``).

The reference (:func:`tests.reference.ref_activation_derivative`) writes each derivative as
a polynomial in a monotone quantity (t = tanh z, s = σ(z)) and takes its exact range from the
endpoints and the closed-form critical points. A self-test compares those polynomials with
mpmath's numerical derivatives, and dense points with the ranges, so the reference cannot
silently be too narrow.
"""

from __future__ import annotations

import math
from fractions import Fraction

import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from abfcert.interval.activations import ACTIVATIONS, get
from abfcert.interval.core import Interval
from tests.reference import (
    RawIv,
    encloses_raw,
    raw,
    raw_point,
    raw_str,
    ref_activation,
    ref_activation_derivative,
)

from .samples import F64, interval_batch, points_inside
from .test_network_containment import Tally

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")

SEEDS = st.integers(0, 2**32 - 1)
BATCH = 40

_A1 = math.atanh(1.0 / math.sqrt(3.0))  # extremes of tanh″
_A2 = math.atanh(math.sqrt(2.0 / 3.0))  # maxima of tanh‴
SPECIALS: dict[str, list[float]] = {
    "tanh": [0.0, _A1, -_A1, _A2, -_A2, 19.06, -19.06, 1e-8],
    "sigmoid": [0.0, 2 * _A1, -2 * _A1, 2 * _A2, -2 * _A2, 36.7, -36.7],
    "softplus": [0.0, 2 * _A1, -2 * _A1, 2 * _A2, -2 * _A2, 36.7, -745.0],
    "square": [0.0, 1e-200, 1e150],
    "identity": [0.0],
    "relu": [0.0, -0.0],
    "abs": [1.0, -1.0],
}
SCALES = {"sigmoid": 12.0, "softplus": 12.0}
SMOOTH = ("tanh", "sigmoid", "softplus", "square", "identity")


def _fast(name: str, which: str, z: Interval) -> Interval:
    act = get(name)
    fn = {"value": act.value, "d1": act.d1, "d2": act.d2, "d3": act.d3}[which]
    assert fn is not None
    return fn(z)


def _ref(name: str, which: str, z: RawIv) -> RawIv:
    if which == "value":
        return ref_activation(name, z)
    return ref_activation_derivative(name, int(which[1]), z)


def check_activation(
    name: str,
    which: str,
    lo: F64,
    hi: F64,
    rng: np.random.Generator,
    *,
    points: int = 4,
    examples: list[str] | None = None,
) -> int:
    """Violations of σ (``which = "value"``) or σ⁽ᵏ⁾ (``"d1"``, ``"d2"``, ``"d3"``) over each
    interval, against the reference range and its values at the endpoints and ``points``
    random points."""
    fast = _fast(name, which, Interval(lo.copy(), hi.copy()))
    return _compare(f"{name}.{which}", fast, name, which, lo, hi, rng, points, examples)


def check_fast_paths(
    name: str,
    lo: F64,
    hi: F64,
    rng: np.random.Generator,
    *,
    points: int = 2,
    examples: list[str] | None = None,
) -> int:
    """Violations of ``Activation.centre`` (σ, σ′, σ″) and ``Activation.box`` (σ, σ′, σ‴),
    the paths the Taylor bounds use (for tanh: ``_tanh_centre`` and ``_tanh_box``)."""
    act = get(name)
    z = Interval(lo.copy(), hi.copy())
    count = 0
    for path, triple, orders in (
        ("centre", act.centre(z), ("value", "d1", "d2")),
        ("box", act.box(z), ("value", "d1", "d3")),
    ):
        for fast, which in zip(triple, orders, strict=True):
            count += _compare(
                f"{name}.{path}.{which}", fast, name, which, lo, hi, rng, points, examples
            )
    return count


def _compare(
    label: str,
    fast: Interval,
    name: str,
    which: str,
    lo: F64,
    hi: F64,
    rng: np.random.Generator,
    points: int,
    examples: list[str] | None,
) -> int:
    tally = Tally(examples)
    pts = points_inside(rng, lo, hi, points)
    for i in range(lo.size):
        f_lo, f_hi = float(fast.lo[i]), float(fast.hi[i])
        ref = _ref(name, which, (raw(lo[i]), raw(hi[i])))
        if not tally.check(
            encloses_raw(f_lo, f_hi, ref),
            lambda i=i, f_lo=f_lo, f_hi=f_hi, ref=ref: (
                f"{label}([{lo[i]!r}, {hi[i]!r}]) = [{f_lo!r}, {f_hi!r}] misses {raw_str(ref)}"
            ),
        ):
            continue
        for p in np.unique(pts[i]):
            ref_p = _ref(name, which, raw_point(float(p)))
            if not tally.check(
                encloses_raw(f_lo, f_hi, ref_p),
                lambda i=i, f_lo=f_lo, f_hi=f_hi, p=p, ref_p=ref_p: (
                    f"{label}([{lo[i]!r}, {hi[i]!r}]) = [{f_lo!r}, {f_hi!r}] misses "
                    f"{raw_str(ref_p)} at {float(p)!r}"
                ),
            ):
                break
    return tally.count


def activation_batch(name: str, rng: np.random.Generator, n: int = BATCH) -> tuple[F64, F64]:
    """Pre-activation intervals: grid, tiny, points, large, wide, around 0 and around the
    derivatives' extrema (a few ulp off)."""
    return interval_batch(rng, n, scale=SCALES.get(name, 4.0), specials=SPECIALS[name])


def _which(name: str) -> list[str]:
    act = ACTIVATIONS[name]
    return ["value", "d1"] + [w for w, f in (("d2", act.d2), ("d3", act.d3)) if f is not None]


_ALL = [(n, w) for n in SPECIALS for w in _which(n) if (n, w) != ("relu", "d1")]
"""relu′ at its kink is tested below (test_relu_derivative_at_zero_is_the_subdifferential);
away from it, ``test_relu_derivative_away_from_zero`` covers it."""


@pytest.mark.parametrize(("name", "which"), _ALL)
@settings(max_examples=3, deadline=None)
@given(seed=SEEDS)
def test_activation_ranges_contain_reference(name: str, which: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    lo, hi = activation_batch(name, rng)
    examples: list[str] = []
    count = check_activation(name, which, lo, hi, rng, examples=examples)
    assert count == 0, "\n".join(examples)


@pytest.mark.parametrize("name", SMOOTH)
@settings(max_examples=3, deadline=None)
@given(seed=SEEDS)
def test_centre_and_box_paths_contain_reference(name: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    lo, hi = activation_batch(name, rng)
    examples: list[str] = []
    count = check_fast_paths(name, lo, hi, rng, examples=examples)
    assert count == 0, "\n".join(examples)


@settings(max_examples=3, deadline=None)
@given(seed=SEEDS)
def test_relu_derivative_away_from_zero(seed: int) -> None:
    rng = np.random.default_rng(seed)
    lo, hi = activation_batch("relu", rng)
    keep = hi != 0.0
    examples: list[str] = []
    count = check_activation("relu", "d1", lo[keep], hi[keep], rng, examples=examples)
    assert count == 0, "\n".join(examples)


def test_tanh_fast_paths_on_points_and_extremes() -> None:
    """Point intervals (where the bound's edge is the true value ± slack) and intervals
    ending exactly at the critical points of tanh″ and tanh‴."""
    rng = np.random.default_rng(11)
    c = np.concatenate([rng.normal(0.0, 3.0, 60), np.array(SPECIALS["tanh"]), [5e-324, -1e-300]])
    lo = np.concatenate([c, c, c - 0.01])
    hi = np.concatenate([c, np.nextafter(c, np.inf), c])
    examples: list[str] = []
    count = check_fast_paths("tanh", lo, hi, rng, points=1, examples=examples)
    for which in ("value", "d1", "d2", "d3"):
        count += check_activation("tanh", which, lo, hi, rng, points=1, examples=examples)
    assert count == 0, "\n".join(examples)


@pytest.mark.parametrize("name", SMOOTH)
def test_infinite_bounds_give_enclosures(name: str) -> None:
    """Unbounded pre-activations (what an overflowed affine layer reports) still give
    enclosures of the range over the extended interval, on every path."""
    inf = math.inf
    lo = np.array([-inf, -inf, 3.0, -inf, -2.0, 1e308])
    hi = np.array([inf, 0.0, inf, -1e300, 1.5, inf])
    if name == "square":  # 2z overflows there: see test_square_derivative_near_overflow
        lo, hi = lo[:-1], hi[:-1]
    rng = np.random.default_rng(0)
    examples: list[str] = []
    count = sum(
        check_activation(name, w, lo, hi, rng, points=0, examples=examples) for w in _which(name)
    )
    count += check_fast_paths(name, lo, hi, rng, points=0, examples=examples)
    assert count == 0, "\n".join(examples)


# --------------------------------------------------------------------------- reference self-tests
_MP = mpmath.MPContext()
_MP.prec = 256

_MP_FN = {
    "tanh": _MP.tanh,
    "sigmoid": lambda x: 1 / (1 + _MP.exp(-x)),
    "softplus": lambda x: _MP.log1p(_MP.exp(x)),
    "square": lambda x: x * x,
}


@pytest.mark.parametrize("name", sorted(_MP_FN))
def test_reference_derivatives_match_mpmath_diff(name: str) -> None:
    """The reference's polynomials in t or s are the derivatives: compare with mpmath's
    numerical differentiation at 256 bits (agreement to 1e-30, the reference has 113 bits)."""
    for x in (-3.1, -0.7, -0.1, 0.0, 0.4, 1.3, 2.9):
        for order in (1, 2, 3):
            lo, hi = ref_activation_derivative(name, order, raw_point(x))
            want = _MP.diff(_MP_FN[name], _MP.mpf(x), order)
            mid = (_MP.make_mpf(lo) + _MP.make_mpf(hi)) / 2
            assert abs(mid - want) < _MP.mpf(10) ** -30, (name, order, x)


_MP_LOW = mpmath.MPContext()
_MP_LOW.prec = 100


@pytest.mark.parametrize("name", ["tanh", "sigmoid", "softplus"])
@pytest.mark.parametrize("order", [1, 2, 3])
def test_reference_ranges_contain_dense_samples(name: str, order: int) -> None:
    """mpmath's numerical derivative (100 bits) at 121 points of intervals that contain the extrema lies
    in the reference range, and the range is nearly attained (within 0.01, the sampling
    gap), so its critical points are the right ones."""
    fn = {
        "tanh": _MP_LOW.tanh,
        "sigmoid": lambda x: 1 / (1 + _MP_LOW.exp(-x)),
        "softplus": lambda x: _MP_LOW.log1p(_MP_LOW.exp(x)),
    }[name]
    for a, b in ((-4.0, 4.0), (-1.5, 0.2), (0.3, 2.5)):
        ref = ref_activation_derivative(name, order, (raw(a), raw(b)))
        r_lo, r_hi = _MP_LOW.make_mpf(ref[0]), _MP_LOW.make_mpf(ref[1])
        vals = [_MP_LOW.diff(fn, _MP_LOW.mpf(float(x)), order) for x in np.linspace(a, b, 121)]
        out = [float(max(r_lo - v, v - r_hi)) for v in vals if not r_lo <= v <= r_hi]
        assert max(out, default=0.0) < 1e-20, (a, b, out)  # numerical diff is not exact
        assert min(vals) - r_lo < 0.01 and r_hi - max(vals) < 0.01, (a, b)


def test_abs_derivative_at_zero_is_the_subdifferential() -> None:
    """abs′ on intervals that reach 0 is [−1, 1] (it was the inverted [1, −1] on [0, 0])."""
    z = Interval(np.array([0.0, -0.0, -1.0, 0.0]), np.array([0.0, 0.0, 0.0, 2.0]))
    d = get("abs").d1(z)
    assert d.lo.tolist() == [-1.0] * 4 and d.hi.tolist() == [1.0] * 4


def test_relu_derivative_at_zero_is_the_subdifferential() -> None:
    """``_relu_d1`` gives hi = 1 only where z.hi > 0, so [0, 0] and [−1, 0] get [0, 0]; the
    subdifferential of relu at 0 is [0, 1] (as abs′ now gives [−1, 1]). Only controller
    Jacobians (used for searches, never in proofs) call it."""
    z = Interval(np.array([0.0, -1.0]), np.array([0.0, 0.0]))
    d = get("relu").d1(z)
    assert d.hi.tolist() == [1.0, 1.0]


def test_square_derivative_near_overflow() -> None:
    """``_square_d1`` scales by 2 without an outward step: for z = 1e308 the lower bound
    becomes +inf, which excludes the true 2e308 (and −inf for z = −1e308 on the upper
    side). Downstream ``core.mul``/``affine_bounds`` turn such bounds into "unknown", so no
    end-to-end bound is wrong, but the function's own enclosure is."""
    z = Interval(np.array([1e308, -1e308]), np.array([1e308, -1e308]))
    d = get("square").d1(z)
    true = 2 * Fraction(1e308)  # beyond the largest float: compare exactly
    assert float(d.lo[0]) <= true and float(d.hi[1]) >= -true
