"""CROWN's linear bounds of the last pre-activation, kept over a box and minimised over its
sub-boxes (the monitor's cheap sub-cell controls): they contain the true values (exact
reference) at points of random sub-boxes, never widen the box's own bounds, and are tighter
than them on small sub-boxes."""

from __future__ import annotations

import numpy as np
import pytest

from abfcert.interval import crown
from tests.interval.test_network_containment import (
    SCALES,
    Tally,
    _assert_sound,
    _check_value_points,
    make_boxes,
    make_case,
)

_ARCHS = [
    ((16,), "relu", 2),
    ((12, 12), "relu", 2),
    ((10, 10, 8), ("relu", "identity", "relu"), 1),
    ((), "relu", 2),  # a single affine layer
]


def _sub_boxes(rng: np.random.Generator, lo: np.ndarray, hi: np.ndarray, frac: float):  # type: ignore[no-untyped-def]
    w = (hi - lo) * frac
    a = lo + rng.random(lo.shape) * (hi - lo - w)
    return a, a + w


@pytest.mark.parametrize("scale", SCALES)
@pytest.mark.parametrize("arch", range(len(_ARCHS)))
def test_linear_bounds_over_sub_boxes_contain_true_values(arch: int, scale: float) -> None:
    widths, hidden, n_out = _ARCHS[arch]
    seed = 900 + 100 * arch + int(scale * 10)
    case = make_case(seed, 3, widths, hidden, n_out=n_out, out_act="identity", scale=scale)
    net = case.build()
    model = crown.CrownModel.build(net)
    rng = np.random.default_rng(seed)
    lo, hi = make_boxes(rng, 12, 3)
    forms = crown.output_linear_bounds(model, lo, hi)
    c_lo, c_hi = crown.output_bounds(model, lo, hi)
    slack = 1e-12 * (1.0 + np.maximum(np.abs(c_lo), np.abs(c_hi)))
    assert (forms.z_lo >= c_lo - slack).all() and (forms.z_hi <= c_hi + slack).all()
    tally = Tally(examples := [])
    rows = np.arange(lo.shape[0])
    for frac in (1.0, 0.3, 0.05):
        s_lo, s_hi = _sub_boxes(rng, lo, hi, frac)
        z_lo, z_hi = crown.linear_bounds_over(forms, rows, s_lo, s_hi)
        assert (z_lo >= forms.z_lo).all() and (z_hi <= forms.z_hi).all()
        for k in range(lo.shape[0]):
            _check_value_points(
                case, tally, f"linear×{frac}", z_lo[k], z_hi[k], s_lo[k], s_hi[k], rng, 3
            )
    _assert_sound(tally.count, examples)


def test_linear_bounds_tighten_on_small_sub_boxes() -> None:
    case = make_case(42, 3, (32, 32), "relu", n_out=2, out_act="identity", scale=1.0)
    model = crown.CrownModel.build(case.build())
    rng = np.random.default_rng(3)
    lo, hi = make_boxes(rng, 20, 3)
    forms = crown.output_linear_bounds(model, lo, hi)
    s_lo, s_hi = _sub_boxes(rng, lo, hi, 1 / 16)
    z_lo, z_hi = crown.linear_bounds_over(forms, np.arange(20), s_lo, s_hi)
    assert np.median((z_hi - z_lo) / (forms.z_hi - forms.z_lo)) < 0.5
