"""Mutation checks: deliberately unsound variants of the interval layer must be caught.

Each test breaks one soundness mechanism with ``monkeypatch`` (undone afterwards) and runs
the same containment checks the real tests use; they must now report violations. If one of
these tests fails, the containment tests have gone blind to that kind of bug.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy

from abfcert.interval import Program, core, rounding
from abfcert.interval import elementary as el

from .containment import check_binary, check_pow, check_program, check_unary
from .samples import F64, interval_batch, pi_multiples

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")

N = 64


def _identity(x: F64) -> F64:
    return x


def _ordinary(rng: np.random.Generator) -> tuple[F64, F64]:
    return interval_batch(rng, N, scale=3.0, kinds=("grid", "tiny", "point", "large"))


def test_containment_checks_pass_unmutated() -> None:
    """The baseline for the tests below: the same batches are sound without the mutation."""
    rng = np.random.default_rng(1)
    for name in ("exp", "sin", "cos", "tan", "atan", "tanh", "softplus"):
        assert check_unary(name, *_ordinary(rng), rng) == 0, name
    for op in ("add", "sub", "mul", "div"):
        assert check_binary(op, *_ordinary(rng), *_ordinary(rng), rng) == 0, op


@pytest.mark.parametrize("name", ["exp", "sin", "cos", "tan", "atan", "tanh"])
def test_dropping_transcendental_slack_is_caught(
    name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(el, "widen_transcendental", lambda r: (r, r))
    rng = np.random.default_rng(2)
    assert check_unary(name, *_ordinary(rng), rng) > 0


def test_dropping_softplus_slack_and_steps_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(el, "TRANSCENDENTAL_REL", 0.0)
    monkeypatch.setattr(el, "down", _identity)
    monkeypatch.setattr(el, "up", _identity)
    rng = np.random.default_rng(3)
    assert check_unary("softplus", *_ordinary(rng), rng) > 0


@pytest.mark.parametrize("op", ["add", "sub", "mul", "div"])
def test_dropping_outward_steps_in_basic_ops_is_caught(
    op: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(core, "down", _identity)
    monkeypatch.setattr(core, "up", _identity)
    rng = np.random.default_rng(4)
    assert check_binary(op, *_ordinary(rng), *_ordinary(rng), rng) > 0


@pytest.mark.parametrize("n", [-3, 2, 3, 6])
def test_dropping_outward_steps_in_powers_is_caught(
    n: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(core, "down", _identity)
    monkeypatch.setattr(core, "up", _identity)
    rng = np.random.default_rng(5)
    assert check_pow(n, *_ordinary(rng), rng) > 0


def test_dropping_period_guard_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without the guard, the float phase misjudges one-ulp intervals around poles of tan
    (and maxima of sin) at |x| ≈ 10⁸..10¹¹."""
    monkeypatch.setattr(el, "_PERIOD_GUARD_ABS", 0.0)
    monkeypatch.setattr(el, "_PERIOD_GUARD_REL", 0.0)
    rng = np.random.default_rng(6)
    found = 0
    for name, offset, step in [("tan", 0.5, 1.0), ("sin", 0.5, 2.0)]:
        ks = [int(k) for k in rng.integers(10**7, 10**10, 300)]
        c = np.array(pi_multiples(ks, offset, step))
        lo = np.concatenate([np.nextafter(c, -np.inf), c])
        hi = np.concatenate([c, np.nextafter(c, np.inf)])
        found += check_unary(name, lo, hi, rng, points=0)
    assert found > 0


def test_ignoring_extrema_and_poles_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(el, "_contains_phase", lambda a, phase, period: np.zeros(a.shape, bool))
    rng = np.random.default_rng(7)
    for name in ("sin", "cos", "tan"):
        lo, hi = interval_batch(rng, N, scale=6.0, kinds=("wide", "grid"))
        assert check_unary(name, lo, hi, rng) > 0, name


def test_ignoring_the_atan2_cut_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    """Replace atan2 by the hull of its corner values (the bug the cut rule prevents): for
    the box y ∈ [−1, 1], x ∈ [−2, −1] the corners give [−2.68, 2.68], which misses the angle
    π at (x, y) = (−1.5, 0)."""

    def corners_only(y: core.Interval, x: core.Interval) -> core.Interval:
        c = np.stack(
            [
                np.arctan2(y.lo, x.lo),
                np.arctan2(y.lo, x.hi),
                np.arctan2(y.hi, x.lo),
                np.arctan2(y.hi, x.hi),
            ]
        )
        lo, hi = (
            rounding.widen_transcendental(c.min(axis=0))[0],
            rounding.widen_transcendental(c.max(axis=0))[1],
        )
        return core.Interval(lo, hi)

    monkeypatch.setattr(el, "atan2", corners_only)
    y_lo, y_hi = np.array([-1.0, -0.5, 0.0]), np.array([1.0, 0.5, 1.0])
    x_lo, x_hi = np.array([-2.0, -3.0, -1.0]), np.array([-1.0, -2.0, 1.0])
    rng = np.random.default_rng(8)
    assert check_binary("atan2", y_lo, y_hi, x_lo, x_hi, rng) > 0


EXPRS = [
    sympy.Symbol("a") * sympy.Symbol("b") - sympy.Rational(1, 3) * sympy.Symbol("c"),
    sympy.Symbol("a") / (1 + sympy.Symbol("b") ** 2) + sympy.Symbol("c") ** 3,
]


@pytest.mark.parametrize("expr", EXPRS, ids=str)
def test_compiler_check_catches_unsound_arithmetic(
    expr: sympy.Expr, monkeypatch: pytest.MonkeyPatch
) -> None:
    syms = sorted(expr.free_symbols, key=str)
    prog = Program([expr], syms)
    rng = np.random.default_rng(9)
    assert check_program(prog, expr, syms, rng, boxes=32) == 0
    monkeypatch.setattr(core, "down", _identity)
    monkeypatch.setattr(core, "up", _identity)
    rng = np.random.default_rng(9)
    assert check_program(prog, expr, syms, rng, boxes=32) > 0
