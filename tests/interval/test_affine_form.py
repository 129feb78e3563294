"""Affine forms (:mod:`abfcert.interval.affine_form`): the form an operation returns must hold
the exact value *at the same ε* — not only somewhere in its range — for every point of the box.

For a point x of a box, ``ε_k = (x_k − c_k)/r_k`` of the input form is exact (a Fraction); the
output form's linear part ``c + a·ε`` is then computed exactly, and the exact value of the
function at x (a Fraction for polynomial maps, a 113-bit mpmath ``iv`` enclosure otherwise)
minus that linear part must lie in the form's remainder. The mutations at the end show that
the check fails when a remainder term is dropped.
"""

from __future__ import annotations

from collections.abc import Callable
from fractions import Fraction
from typing import Any

import numpy as np
import pytest
import sympy
from hypothesis import given, settings
from hypothesis import strategies as st

from abfcert.interval import affine_form as af
from abfcert.interval import chord
from abfcert.interval import elementary as iv
from abfcert.interval.activations import tanh_d1, tanh_d2
from abfcert.interval.affine import AffineLayer
from abfcert.interval.compiler import Program
from abfcert.interval.core import Interval
from abfcert.interval.form_program import DERIVATIVES, evaluate_forms
from abfcert.systems.language import symbol
from abfcert.systems.parser import parse_expression
from tests.reference import ends, iv_eval_sympy, iv_of, r_atan, r_exp, r_sin, r_tanh

N_POINTS = 6


def _frac(x: Any) -> Fraction:
    """An exact float, mpmath number or Fraction as a Fraction."""
    if isinstance(x, Fraction):
        return x
    if isinstance(x, float | int | np.floating):
        return Fraction(float(x))
    sign, man, exp, _ = x._mpf_  # exact: (−1)^sign · man · 2^exp
    return (-1) ** sign * Fraction(int(man)) * Fraction(2) ** int(exp)


def _epsilon(x_form: af.Form, row: int, p: np.ndarray) -> list[Fraction]:
    """The exact ε of the point ``p`` of row ``row`` in an input form made by ``from_box``."""
    eps = [
        (Fraction(float(p[k])) - Fraction(float(x_form.c[row, k])))
        / Fraction(float(x_form.a[row, k, k]))
        for k in range(p.size)
    ]
    assert all(-1 <= e <= 1 for e in eps)
    return eps


def _holds(form: af.Form, idx: tuple[int, ...], eps: list[Fraction], ref: tuple[Any, Any]) -> bool:
    """Whether ``ref`` (an exact enclosure of the true value) minus the form's linear part at
    ``eps`` lies in the form's remainder at element ``idx``."""
    lin = _frac(form.c[idx]) + sum(
        (_frac(form.a[idx][k]) * e for k, e in enumerate(eps)), Fraction(0)
    )
    lo, hi = _frac(ref[0]) - lin, _frac(ref[1]) - lin
    return bool(form.e.lo[idx] <= lo) and bool(hi <= form.e.hi[idx])


def _box(draw: st.DrawFn, n: int, rows: int, span: float) -> tuple[np.ndarray, np.ndarray]:
    vals = st.floats(-span, span, allow_nan=False, width=64)
    lo = np.array([[draw(vals) for _ in range(n)] for _ in range(rows)])
    w = np.array([[draw(st.floats(1e-6, 2.0)) for _ in range(n)] for _ in range(rows)])
    return lo, lo + w


@st.composite
def boxes(draw: st.DrawFn, n: int = 3, rows: int = 4, span: float = 3.0) -> Any:
    lo, hi = _box(draw, n, rows, span)
    seed = draw(st.integers(0, 2**31))
    rng = np.random.default_rng(seed)
    x = lo[:, None, :] + (hi - lo)[:, None, :] * rng.random((rows, N_POINTS, n))
    x = np.concatenate([lo[:, None, :], hi[:, None, :], x], axis=1)  # corners of ε too
    return lo, hi, x, rng


def _check_all(
    out: af.Form, x_form: af.Form, pts: np.ndarray, ref: Callable[[np.ndarray], tuple[Any, Any]]
) -> int:
    """Violations over every row and point; ``ref(point) -> enclosure`` of the true value."""
    bad = 0
    for row in range(pts.shape[0]):
        for p in pts[row]:
            if not _holds(out, (row,), _epsilon(x_form, row, p), ref(p)):
                bad += 1
    return bad


def _exact(v: Fraction) -> tuple[Fraction, Fraction]:
    return v, v


def _hull(vs: Any) -> tuple[Fraction, Fraction]:
    v = list(vs)
    return min(v), max(v)


def _iv(v: Any) -> tuple[Any, Any]:
    return ends(v)


W = np.array([[0.7, -1.3, 0.25], [-2.0, 0.5, 1.0]])
B = np.array([0.125, -0.3])


def _w_row(p: np.ndarray, i: int) -> Fraction:
    return sum((Fraction(float(W[i, k])) * Fraction(float(p[k])) for k in range(3)), Fraction(0))


def _w_iv(p: np.ndarray, i: int) -> Any:
    acc = iv_of(float(B[i]))
    for k in range(3):
        acc = acc + iv_of(float(W[i, k])) * iv_of(float(p[k]))
    return acc


def _linear(x: af.Form) -> af.Form:
    return af.linear(x, AffineLayer.build(W, B), AffineLayer.build(W))


CASES: dict[str, tuple[Callable[[af.Form], af.Form], Callable[[np.ndarray], tuple[Any, Any]]]] = {
    "linear": (lambda x: _linear(x).column(0), lambda p: _exact(_w_row(p, 0) + Fraction(0.125))),
    "times": (
        lambda x: af.times(x.column(0), x.column(1)),
        lambda p: _exact(Fraction(float(p[0])) * Fraction(float(p[1]))),
    ),
    "squared difference": (
        lambda x: af.squared(af.plus(x.column(0), af.negate(x.column(2)))),
        lambda p: _exact((Fraction(float(p[0])) - Fraction(float(p[2]))) ** 2),
    ),
    "product of layer outputs": (
        lambda x: af.times(_linear(x).column(0), _linear(x).column(1)),
        lambda p: _iv(_w_iv(p, 0) * _w_iv(p, 1)),
    ),
    "tanh": (
        lambda x: af.apply(_linear(x).column(1), iv.tanh, tanh_d1),
        lambda p: _iv(r_tanh(_w_iv(p, 1))),
    ),
    "tanh, chord slope": (
        lambda x: af.apply(_linear(x).column(1), iv.tanh, tanh_d1, chord.TANH),
        lambda p: _iv(r_tanh(_w_iv(p, 1))),
    ),
    "tanh', chord slope": (
        lambda x: af.apply(_linear(x).column(0), tanh_d1, tanh_d2, chord.TANH_D1),
        lambda p: _iv(1 - r_tanh(_w_iv(p, 0)) ** 2),
    ),
    "atan, chord slope": (
        lambda x: af.apply(_linear(x).column(0), iv.atan, DERIVATIVES["atan"], chord.ATAN),
        lambda p: _iv(r_atan(_w_iv(p, 0))),
    ),
    "atan": (
        lambda x: af.apply(x.column(0), iv.atan, DERIVATIVES["atan"]),
        lambda p: _iv(r_atan(iv_of(float(p[0])))),
    ),
    "sin": (
        lambda x: af.apply(x.column(2), iv.sin, iv.cos),
        lambda p: _iv(r_sin(iv_of(float(p[2])))),
    ),
    "exp": (
        lambda x: af.apply(x.column(1), iv.exp, iv.exp),
        lambda p: _iv(r_exp(iv_of(float(p[1])))),
    ),
    "relu": (
        lambda x: af.relu(_linear(x).column(0)),
        lambda p: _exact(max(_w_row(p, 0) + Fraction(0.125), Fraction(0))),
    ),
    "scaled sum": (
        lambda x: af.scale(af.shift(x.column(1), Interval.of(0.1)), Interval.of(-0.7, -0.69)),
        lambda p: _hull(
            Fraction(k) * (Fraction(float(p[1])) + Fraction(0.1)) for k in (-0.7, -0.69)
        ),
    ),
}


@pytest.mark.parametrize("name", sorted(CASES))
@settings(max_examples=25, deadline=None)
@given(data=boxes())
def test_each_operation_holds_the_value_at_its_epsilon(name: str, data: Any) -> None:
    lo, hi, pts, _ = data
    op, ref = CASES[name]
    x = af.from_box(lo, hi)
    assert _check_all(op(x), x, pts, ref) == 0


@settings(max_examples=25, deadline=None)
@given(data=boxes())
def test_x_minus_x_is_zero_up_to_rounding(data: Any) -> None:
    """The point of the forms: a quantity less itself has no width (intervals double it)."""
    lo, hi, _, _ = data
    x = af.from_box(lo, hi)
    y = af.plus(_linear(x).column(0), af.negate(_linear(x).column(0)))
    r = af.range_of(y)
    assert (r.hi - r.lo <= 1e-12 * (1 + np.abs(lo).max() + np.abs(hi).max())).all()


def _bicycle() -> tuple[Program, list[sympy.Expr], list[str]]:
    names = ["theta_e", "v_x", "v_y", "r", "delta", "kappa", "d_e"]
    texts = [
        "v_x*sin(theta_e) + v_y*cos(theta_e)",
        "r - kappa*(v_x*cos(theta_e) - v_y*sin(theta_e))/(1 - kappa*d_e)",
        "(-20000*(atan((v_y + 2.175*r)/v_x) - delta)*cos(delta) - 20000*atan((v_y - 2.175*r)/v_x))/1600 - v_x*r",
    ]
    exprs = [parse_expression(t, names, field="test") for t in texts]
    return Program(exprs, [symbol(n) for n in names]), exprs, names


@settings(max_examples=15, deadline=None)
@given(data=boxes(n=7, rows=3, span=1.0))
def test_a_compiled_program_holds_its_values(data: Any) -> None:
    """The dynamic bicycle's rows (atan of a quotient, products with cos and sin, a divisor
    1 − κ d_e): the forms of a compiled program, checked point by point against mpmath."""
    lo, hi, pts, _ = data
    lo, hi = lo.copy(), hi.copy()
    shift = np.array([0.0, 8.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # v_x ∈ [7, 11]: away from 0
    scale = np.array([0.3, 1.0, 1.0, 0.5, 0.3, 0.01, 1.0])
    lo, hi = lo * scale + shift, hi * scale + shift
    pts = pts * scale + shift
    prog, exprs, names = _bicycle()
    x = af.from_box(lo, hi)
    outs = evaluate_forms(prog, [x.column(i) for i in range(7)])
    syms = [symbol(n) for n in names]
    for out, expr in zip(outs, exprs, strict=True):

        def ref(p: np.ndarray, expr: sympy.Expr = expr) -> tuple[Any, Any]:
            v = iv_eval_sympy(expr, {s: (float(p[i]), float(p[i])) for i, s in enumerate(syms)})
            assert v is not None
            return ends(v)

        assert _check_all(out, x, pts, ref) == 0


def test_the_forms_are_tighter_than_intervals_on_a_correlated_expression() -> None:
    """v_x sin θ − (v_x + 10⁻³) sin θ over a small box: the forms keep the cancellation."""
    lo = np.array([[0.1, 9.0]])
    hi = np.array([[0.15, 9.5]])
    prog = Program(
        [parse_expression("v_x*sin(t) - (v_x + 0.001)*sin(t)", ["t", "v_x"], field="test")],
        [symbol("t"), symbol("v_x")],
    )
    x = af.from_box(lo, hi)
    form = af.range_of(evaluate_forms(prog, [x.column(0), x.column(1)])[0])
    box = prog.evaluate([Interval(lo[:, 0], hi[:, 0]), Interval(lo[:, 1], hi[:, 1])])[0]
    assert form.hi[0] - form.lo[0] < 0.1 * (box.hi[0] - box.lo[0])


# --------------------------------------------------------------------------- mutations
def _run_cases(names: list[str], seed: int = 3) -> int:
    rng = np.random.default_rng(seed)
    bad = 0
    for _ in range(10):
        lo = rng.uniform(-2, 2, size=(4, 3))
        hi = lo + rng.uniform(0.1, 1.5, size=(4, 3))
        pts = lo[:, None, :] + (hi - lo)[:, None, :] * rng.random((4, N_POINTS, 3))
        x = af.from_box(lo, hi)
        for name in names:
            op, ref = CASES[name]
            bad += _check_all(op(x), x, pts, ref)
    return bad


def test_dropping_the_product_remainder_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    assert _run_cases(["times"]) == 0
    real = af.collapse

    def no_remainder(c: Interval, a: Interval, e: Interval) -> af.Form:
        z = np.zeros(c.shape)
        return real(c, a, Interval(z, z))

    monkeypatch.setattr(af, "collapse", no_remainder)
    assert _run_cases(["times"]) > 0


def test_a_relu_without_its_offset_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    assert _run_cases(["relu"]) == 0

    def relu_no_mu(x: af.Form) -> af.Form:  # the chord's lower line only
        r = af.range_of(x)
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = np.clip(r.hi / (r.hi - r.lo), 0.0, 1.0)
        lam = np.where(r.lo >= 0, 1.0, np.where(r.hi <= 0, 0.0, lam))
        return af.scale(x, Interval(lam, lam))

    monkeypatch.setattr(af, "relu", relu_no_mu)
    assert _run_cases(["relu"]) > 0


def test_a_mean_value_form_without_its_slope_term_is_caught(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    assert _run_cases(["tanh", "exp"]) == 0
    real = af.apply

    def tangent_only(x: af.Form, value: Any, d1: Any) -> af.Form:  # φ′(R) → φ′(t₀)
        t0 = Interval(x.c, x.c)
        return real(x, value, lambda t: d1(t0))

    monkeypatch.setattr(af, "apply", tangent_only)
    assert _run_cases(["tanh", "exp"]) > 0


def test_unknown_forms_stay_unknown() -> None:
    lo = np.array([[0.0, -np.inf]])
    hi = np.array([[1.0, 1.0]])
    x = af.from_box(lo, hi)
    r = af.range_of(af.times(x.column(0), x.column(1)))
    assert r.lo[0] == -np.inf and r.hi[0] == np.inf
