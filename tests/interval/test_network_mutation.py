"""Mutation checks for the network bounds: deliberately unsound variants must be caught.

Each test breaks one soundness mechanism with ``monkeypatch`` (undone afterwards), rebuilds
the networks (most constants are computed at build time) and runs the checks of
``test_network_containment`` / ``test_network_activations``, which must now report
violations. The same cases pass unmutated (:func:`test_cases_pass_unmutated`). If a test here
fails, the containment tests have gone blind to that kind of bug.

Mechanisms whose removal is *not* observable (the mutated code stays sound on every case we
can construct, because another margin covers the same error): ``rounding.TRANSCENDENTAL_REL
→ 0`` alone (the outward ``down``/``up`` steps left in ``widen_transcendental`` still cover
numpy's ≈1-ulp tanh; removing the whole widening *is* caught below) and ``taylor._TANH_E``
(its centre value ``tanh(zm) ± (hw + E)`` already has ``hw ≥ 7u|z|`` from the affine radius,
above the library error).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from abfcert.interval import activations, affine, crown
from abfcert.interval import elementary as el
from abfcert.interval.affine import AffineLayer
from abfcert.interval.core import Interval

from .samples import F64
from .test_network_activations import activation_batch, check_activation, check_fast_paths
from .test_network_containment import (
    absorbing_dot_operands,
    absorbing_linear_operands,
    cancelling_boxes,
    cancelling_case,
    check_affine,
    check_crown,
    check_dot,
    check_ibp,
    check_linear_lower,
    check_taylor,
    make_boxes,
    make_case,
)

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")

Check = Callable[[], int]


def _seeded(fn: Callable[..., int], *args: Any, **kwargs: Any) -> Check:
    """``fn(*args, rng, **kwargs)`` with a fresh generator per call, so the mutated run
    samples the same points as the baseline (and hits the reference caches)."""

    def run() -> int:
        return fn(*args, np.random.default_rng(0), **kwargs)

    return run


def _affine_checks() -> list[Check]:
    rng = np.random.default_rng(21)
    w = rng.normal(0.0, 2.0, (6, 5))
    b = rng.normal(0.0, 1.0, 6)
    lo, hi = make_boxes(rng, 30, 5, kinds=("point", "tiny", "large"))
    return [lambda: check_affine(AffineLayer.build(w, b), lo, hi)]


def _ibp_checks() -> list[Check]:
    """Point and tiny boxes; hidden activations without transcendental slack (relu,
    identity, square), whose exact ranges leave only the affine error terms as margin."""
    checks: list[Check] = []
    for seed, widths, hidden in [
        (31, (12, 10), "relu"),
        (32, (10, 8), "identity"),
        (33, (8, 8), ("square", "relu")),
    ]:
        case = make_case(seed, 3, widths, hidden, n_out=2)
        lo, hi = make_boxes(np.random.default_rng(seed), 6, 3, kinds=("point", "tiny"))
        checks.append(_seeded(check_ibp, case, lo, hi))
    return checks


def _dot_checks() -> list[Check]:
    return [
        lambda: check_dot(*absorbing_dot_operands()),
        lambda: check_linear_lower(*absorbing_linear_operands()),
    ]


def _crown_checks() -> list[Check]:
    checks: list[Check] = []
    for seed, widths, hidden in [
        (41, (12, 12), "relu"),
        (42, (8, 8, 8), ("relu", "identity", "relu")),
        (43, (12, 12), "identity"),
    ]:
        case, x0 = cancelling_case(seed, widths, hidden)
        lo, hi = cancelling_boxes(np.random.default_rng(seed), x0, 6)
        checks.append(_seeded(check_crown, case, lo, hi, points=2))
    return checks


_REMAINDER_ACTS = ("tanh", "sigmoid", "softplus")


def _taylor_checks(act: str) -> Check:
    case = make_case(51 + len(act), 3, (16,), act, scale=5.0)
    lo, hi = make_boxes(np.random.default_rng(51), 6, 3, kinds=("grid",))
    return _seeded(check_taylor, case, lo, hi, points=3, corners=2)


def _tanh_batch() -> tuple[F64, F64]:
    """tanh intervals, a third of them points (where the true value is the bound's edge)."""
    lo, hi = activation_batch("tanh", np.random.default_rng(61), 45)
    return np.concatenate([lo, lo[:15]]), np.concatenate([hi, lo[:15]])


def _fast_path_check() -> Check:
    lo, hi = _tanh_batch()
    return _seeded(check_fast_paths, "tanh", lo, hi, points=1)


def _tanh_range_checks(which: tuple[str, ...]) -> list[Check]:
    lo, hi = _tanh_batch()
    return [_seeded(check_activation, "tanh", w, lo, hi, points=1) for w in which]


# the constructors are cheap; the references are cached on the Case objects they hold
_AFFINE = _affine_checks()
_IBP = _ibp_checks()
_DOT = _dot_checks()
_CROWN = _crown_checks()
_TAYLOR = {act: _taylor_checks(act) for act in _REMAINDER_ACTS}
_FAST_PATH = _fast_path_check()
_TANH_RANGES = _tanh_range_checks(("value", "d1", "d2", "d3"))


def test_cases_pass_unmutated() -> None:
    """The baseline: every case used below is sound without a mutation."""
    checks = [*_AFFINE, *_IBP, *_DOT, *_CROWN, *_TAYLOR.values(), _FAST_PATH, *_TANH_RANGES]
    assert [c() for c in checks] == [0] * len(checks)


def _zero_gamma(n: int) -> float:
    return 0.0


# ------------------------------------------------------------------ (a) γ_n in the matrix products
def test_dropping_gamma_in_affine_layers_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    """``γ_n = 0`` in ``affine`` (κ = 2ρ, β = FLOOR; also the dot products' error term): the
    exact affine ranges, the IBP bounds on point boxes and the absorbed sums all fail."""
    monkeypatch.setattr(affine, "gamma", _zero_gamma)
    assert all(c() > 0 for c in _AFFINE)
    assert all(c() > 0 for c in _IBP)
    assert all(c() > 0 for c in _DOT)


def test_affine_layer_without_error_terms_is_caught() -> None:
    """A layer with κ = 0, β = 0 and ``Wa = |W/2|`` (factor 1) is naive float IBP."""
    rng = np.random.default_rng(22)
    w, b = rng.normal(0.0, 2.0, (6, 5)), rng.normal(0.0, 1.0, 6)
    good = AffineLayer.build(w, b)
    naive = dataclasses.replace(
        good,
        kappa=0.0,
        beta=np.zeros_like(good.beta),
        abs_t=np.ascontiguousarray(np.abs(w * 0.5).T),
    )
    lo, hi = make_boxes(rng, 30, 5, kinds=("point", "tiny", "grid"))
    assert check_affine(good, lo, hi) == 0
    assert check_affine(naive, lo, hi) > 0


def test_dot_as_minimum_over_corner_sums_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    """The public-tool pitfall: ``min`` over the four sums ``Σ a_{lo/hi} b_{lo/hi}`` (all
    coordinates at the same corner) instead of the sum of per-coordinate minima."""

    def corner_sums(a_lo: F64, a_hi: F64, b_lo: F64, b_hi: F64) -> F64:
        sums = [(a * b).sum(axis=-1) for a in (a_lo, a_hi) for b in (b_lo, b_hi)]
        low: F64 = np.minimum.reduce(sums)
        return low - 1e-9 * (1.0 + np.abs(low))

    monkeypatch.setattr(affine, "dot_lower", corner_sums)
    rng = np.random.default_rng(23)
    a_lo = rng.normal(0.0, 1.0, (40, 4))
    b_lo = rng.normal(0.0, 1.0, (40, 4))
    assert check_dot(a_lo, a_lo + 0.5, b_lo, b_lo + 0.5) > 0


# ------------------------------------------------------------------ (b) tanh slack
def test_dropping_tanh_slack_in_fast_paths_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    """``activations._E = 0``: ``_tanh_centre``/``_tanh_box`` give the library value itself."""
    monkeypatch.setattr(activations, "_E", 0.0)
    assert _FAST_PATH() > 0


def test_dropping_tanh_derivative_pads_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    """The fast paths' σ′, σ″, σ‴ pads (``_PAD_D1``, ``_PAD_D2``, ``_PAD_D3``) set to 0."""
    for name in ("_PAD_D1", "_PAD_D2", "_PAD_D3"):
        monkeypatch.setattr(activations, name, 0.0)
    assert _FAST_PATH() > 0


def test_dropping_tanh_value_slack_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    """No slack on the library tanh at all: neither ``widen_transcendental`` (interval
    ``elementary.tanh``) nor ``activations._E`` (the activation's own fast value path, where
    it has one): interval tanh on points misses the true value."""
    monkeypatch.setattr(el, "widen_transcendental", lambda r: (r, r))
    monkeypatch.setattr(activations, "_E", 0.0)
    assert _TANH_RANGES[0]() > 0


def test_ignoring_derivative_extrema_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    """σ″ and σ‴ ranges from the endpoint values only (interior extrema forgotten)."""

    def endpoints_only(
        lo_pts: list[F64], hi_pts: list[F64], extras: list[tuple[np.ndarray, float, float]]
    ) -> Interval:
        return Interval(np.minimum.reduce(lo_pts), np.maximum.reduce(hi_pts))

    monkeypatch.setattr(activations, "_range_from_points", endpoints_only)
    lo, hi = activation_batch("tanh", np.random.default_rng(62), 40)
    wide_lo, wide_hi = np.array([-3.0, -1.0, 0.2]), np.array([3.0, 0.5, 2.0])
    lo, hi = np.concatenate([lo, wide_lo]), np.concatenate([hi, wide_hi])
    rng = np.random.default_rng(0)
    assert check_activation("tanh", "d2", lo, hi, rng, points=1) > 0
    assert check_activation("sigmoid", "d3", lo, hi, rng, points=1) > 0


# ------------------------------------------------------------------ (c) CROWN error terms
def test_dropping_crown_error_terms_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    """``γ = 0`` in ``crown`` (the folded first step, the backward products, the constant
    additions): on cancelling outputs the CROWN lower bound rises above the true value."""
    monkeypatch.setattr(crown, "gamma", _zero_gamma)
    assert all(c() > 0 for c in _CROWN)


# ------------------------------------------------------------------ (d) Taylor remainder
@pytest.mark.parametrize("act", _REMAINDER_ACTS)
def test_dropping_taylor_remainder_is_caught(act: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """σ‴ ≡ 0 in ``Activation.box`` drops ``Σ M_j ½ σ‴(Z_j) [0, ρ_j²]``: the first-order
    bound ``∇B(c) ± |H(c)| r`` misses the true gradient at corners of grid cells."""
    original = activations.ACTIVATIONS[act]

    def box_without_d3(z: Interval) -> tuple[Interval, Interval, Interval]:
        v, d1, _ = original.box(z)
        return v, d1, Interval(np.zeros_like(z.lo), np.zeros_like(z.hi))

    monkeypatch.setitem(
        activations.ACTIVATIONS, act, dataclasses.replace(original, fast_box=box_without_d3)
    )
    assert _TAYLOR[act]() > 0
