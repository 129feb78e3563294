"""Chord-slope error bounds (:mod:`abfcert.interval.chord`) against mpmath.

``chord_error(φ, [l, u], k)`` must contain ``φ(t) − k t`` for every t of [l, u]. Its bound is
tightest, and most at risk, at the interior extremes of the error, where φ′ = k; the test
takes the extremes of the float error on a dense grid (and the ends and inflection points) and
evaluates the exact error there with mpmath's interval arithmetic. A shape with the wrong
convexity must be caught by the same check, and the chord form must be much narrower than
the mean-value form where φ is one-signed in curvature (the reason it exists).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from abfcert.interval import affine_form as af
from abfcert.interval import chord
from abfcert.interval import elementary as iv
from abfcert.interval.activations import tanh_d1, tanh_d2
from abfcert.interval.core import Interval
from abfcert.interval.form_program import DERIVATIVES
from tests.reference import ends, iv_of, r_atan, r_tanh

IntervalFn = Callable[[Interval], Interval]


def _r_tanh_d1(x: Any) -> Any:
    t = r_tanh(x)
    return 1 - t * t


FUNCTIONS: dict[str, tuple[chord.Curvature, IntervalFn, IntervalFn, Callable[[Any], Any]]] = {
    "tanh": (chord.TANH, iv.tanh, tanh_d1, r_tanh),
    "atan": (chord.ATAN, iv.atan, DERIVATIVES["atan"], r_atan),
    "tanh'": (chord.TANH_D1, tanh_d1, tanh_d2, _r_tanh_d1),
}


def _probe_points(shape: chord.Curvature, lo: float, hi: float, k: float) -> list[float]:
    """The ends, the inflection points inside, and the extremes of the float error on a grid
    (with their grid neighbours)."""
    t = np.linspace(lo, hi, 4001)
    e = shape.point(t) - k * t
    out = [lo, hi, *(c for c in shape.inflections if lo <= c <= hi)]
    for i in (int(np.argmax(e)), int(np.argmin(e))):
        out += [float(t[j]) for j in range(max(0, i - 1), min(t.size, i + 2))]
    return out


def _violations(name: str, shape: chord.Curvature, lo: F, hi: F, k: F) -> int:
    """Points where the exact error leaves the bound (shape may be a mutant of name's)."""
    _, value, d1, ref = FUNCTIONS[name]
    e = chord.chord_error(value, d1, shape, lo, hi, k)
    bad = 0
    for i in range(lo.size):
        for t in _probe_points(FUNCTIONS[name][0], float(lo[i]), float(hi[i]), float(k[i])):
            x = iv_of(t)
            a, b = ends(ref(x) - iv_of(float(k[i])) * x)
            bad += int(not (e.lo[i] <= a and b <= e.hi[i]))
    return bad


F = np.ndarray


@st.composite
def ranges(draw: st.DrawFn, span: float = 5.0) -> tuple[F, F]:
    n = 4
    lo = np.array([draw(st.floats(-span, span, allow_nan=False)) for _ in range(n)])
    w = np.array([draw(st.one_of(st.floats(1e-9, 1e-3), st.floats(1e-3, 4.0))) for _ in range(n)])
    return lo, lo + w


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
@settings(max_examples=30, deadline=None)
@given(r=ranges(), slope=st.sampled_from(["chord", "other"]), seed=st.integers(0, 2**31))
def test_the_error_bound_contains_the_exact_error(
    name: str, r: tuple[F, F], slope: str, seed: int
) -> None:
    """For the chord slope and for any other float slope (soundness must not rest on it)."""
    lo, hi = r
    shape = FUNCTIONS[name][0]
    k = chord.chord_slope(shape, lo, hi)
    if slope == "other":
        k = k + np.random.default_rng(seed).uniform(-0.5, 0.5, k.shape)
    assert _violations(name, shape, lo, hi, k) == 0


def test_a_shape_with_the_wrong_convexity_is_caught() -> None:
    """The tangent side is sound only where the convexity is right: flip it and the bound
    misses the interior extreme."""
    rng = np.random.default_rng(0)
    lo = rng.uniform(0.2, 2.0, 20)
    hi = lo + rng.uniform(0.5, 1.5, 20)
    for name in ("tanh", "atan"):
        shape = FUNCTIONS[name][0]
        k = chord.chord_slope(shape, lo, hi)
        assert _violations(name, shape, lo, hi, k) == 0
        flipped = chord.Curvature(
            shape.inflections, not shape.convex_first, shape.point, shape.d1, shape.d2, True
        )
        assert _violations(name, flipped, lo, hi, k) > 0


def test_an_inflection_point_without_its_guard_is_caught() -> None:
    """tanh′ with its inflection points moved inward by 0.05 (and no guard): the pieces next
    to them are then assumed convex where tanh′ is still concave, and the bound misses."""
    shape = chord.TANH_D1
    c = shape.inflections[1]
    moved = chord.Curvature(
        (-c + 0.05, c - 0.05), True, shape.point, shape.d1, shape.d2, exact=True
    )
    lo = np.full(8, c - 0.05)
    hi = lo + np.linspace(0.01, 0.05, 8)
    k = chord.chord_slope(shape, lo, hi) + 0.2  # an extreme of the error inside the sliver
    assert _violations("tanh'", shape, lo, hi, k) == 0
    assert _violations("tanh'", moved, lo, hi, k) > 0


@pytest.mark.parametrize("name", ["tanh", "atan"])
def test_the_chord_form_is_narrower_than_the_mean_value_form(name: str) -> None:
    """On one-signed curvature (x ∈ [0.3, 1.3] and its mirror) the form ``apply`` returns
    with the shape has less than half the remainder of the mean-value form."""
    shape, value, d1, _ = FUNCTIONS[name]
    lo = np.array([[0.3], [-1.3]])
    hi = lo + 1.0
    x = af.from_box(lo, hi).column(0)
    mv = af.apply(x, value, d1)
    ch = af.apply(x, value, d1, shape)
    assert ((ch.e.hi - ch.e.lo) < 0.5 * (mv.e.hi - mv.e.lo)).all()


def test_unbounded_ranges_give_an_unknown_error() -> None:
    lo = np.array([-np.inf, 0.0])
    hi = np.array([1.0, np.inf])
    e = chord.chord_error(iv.tanh, tanh_d1, chord.TANH, lo, hi, np.zeros(2))
    assert (e.lo == -np.inf).all() and (e.hi == np.inf).all()
