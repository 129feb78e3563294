"""The interval kernels' fast paths give the very floats of their plain formulas (so they cannot
change a bound or a certificate): ``mul`` with a point operand against the four products,
``up``/``down`` in place against ``x ± (|x|·2⁻⁵² + 2⁻¹⁰⁷⁴)``, ``sanitize`` by fmax/fmin against
the NaN test, on arrays full of the awkward values (±0, subnormals, ±inf, NaN, huge)."""

from __future__ import annotations

import numpy as np
import pytest

from abfcert.interval import core, rounding
from abfcert.interval.core import INF, Interval, mul, sanitize

# inf × 0, overflow and NaN are what these tests are about
pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")

SPECIAL = np.array(
    [0.0, -0.0, 5e-324, -5e-324, 2.2e-308, 1.0, -1.0, 1e308, -1e308, INF, -INF, np.nan, 3.0]
)


def _values(seed: int, n: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=n) * 10.0 ** rng.integers(-300, 300, size=n).astype(float)
    odd = rng.random(n) < 0.3
    x[odd] = rng.choice(SPECIAL, size=int(odd.sum()))
    return x


def _four_products(a: Interval, b: Interval) -> Interval:
    p1, p2, p3, p4 = a.lo * b.lo, a.lo * b.hi, a.hi * b.lo, a.hi * b.hi
    lo = rounding.down(np.minimum(np.minimum(p1, p2), np.minimum(p3, p4)))
    hi = rounding.up(np.maximum(np.maximum(p1, p2), np.maximum(p3, p4)))
    return Interval(*sanitize(lo, hi))


def _same(x: np.ndarray, y: np.ndarray) -> bool:
    """Bitwise equal (the sign of zero included), NaN where the other is NaN."""
    nan = np.isnan(x)
    return bool(
        np.array_equal(nan, np.isnan(y))
        and np.array_equal(x[~nan].view(np.int64), y[~nan].view(np.int64))
    )


@pytest.mark.parametrize("seed", range(4))
def test_point_products_are_the_four_products(seed: int) -> None:
    n = 4000
    lo, hi = _values(seed, n), _values(seed + 10, n)
    a = Interval(np.minimum(lo, hi), np.maximum(lo, hi))
    x = _values(seed + 20, n)
    point = Interval(x, x)
    for got, want in (
        (mul(a, point), _four_products(a, Interval(x.copy(), x.copy()))),
        (mul(point, a), _four_products(Interval(x.copy(), x.copy()), a)),
        (mul(point, point), _four_products(Interval(x.copy(), x.copy()), Interval(x, x.copy()))),
    ):
        assert _same(got.lo, want.lo) and _same(got.hi, want.hi)


def test_the_fast_path_is_taken_only_for_one_shared_array(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[int] = []
    plain = core._mul_point
    monkeypatch.setattr(core, "_mul_point", lambda a, x: calls.append(1) or plain(a, x))
    x = np.array([1.0, 2.0])
    a = Interval(np.array([-1.0, 0.5]), np.array([2.0, 0.5]))
    mul(a, Interval(x, x))
    mul(Interval(x, x), a)
    assert len(calls) == 2
    mul(a, Interval(x, x.copy()))  # equal bounds in two arrays: the four products
    assert len(calls) == 2


@pytest.mark.parametrize("seed", range(4))
def test_outward_steps_in_place_are_the_formula(seed: int) -> None:
    x = _values(seed, 5000).reshape(50, 100)
    with np.errstate(invalid="ignore", over="ignore"):
        step = np.abs(x) * 2.0**-52 + 2.0**-1074
        assert _same(rounding.up(x), x + step)
        assert _same(rounding.down(x), x - step)
        view = np.broadcast_to(x[:1], x.shape)  # read-only input: a new array comes back
        assert _same(rounding.up(view), view + step[:1])
    assert rounding.up(np.float64(1.0)) > 1.0 and rounding.down(1.0) < 1.0


def test_sanitize_is_the_nan_test() -> None:
    lo, hi = _values(1, 3000), _values(2, 3000)
    s_lo, s_hi = sanitize(lo, hi)
    assert _same(s_lo, np.where(np.isnan(lo), -INF, lo))
    assert _same(s_hi, np.where(np.isnan(hi), INF, hi))
