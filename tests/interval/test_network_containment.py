"""Containment of the sound network bounds (affine layers, IBP value and Jacobian, Taylor,
CROWN, interval dot products) against references in exact or 113-bit directed arithmetic.

Two kinds of check, each a function returning its *number of violations* (so
``test_network_mutation`` can run them on deliberately broken code and require failures):

* **containment**: the fast enclosure must contain the reference computed with the same
  structure (exact rationals for affine maps and dot products; :func:`tests.reference.ref_forward`
  and :func:`~tests.reference.ref_jacobian` for IBP, which round only the activations);
* **points**: the true value at corners and random points of the box, enclosed by the
  reference on a point box (width ≈ 2⁻¹¹⁰ relative), must lie inside the fast enclosure. This
  is the only check for Taylor and CROWN bounds, which are tighter than IBP by design.

Networks are random and seeded (first-layer weight scales 0.5, 2, 5, 20; 1–3 hidden layers);
boxes are grid-sized, tiny, points, large-magnitude and wide. Network coordinates throughout.

The checks call the library through its modules at call time, so monkeypatched functions and
constants take effect.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from abfcert.interval import affine, crown, mlp, taylor
from abfcert.interval.affine import AffineLayer
from abfcert.interval.mlp import Network
from abfcert.interval.rounding import U
from tests.reference import (
    Layer,
    RawIv,
    encloses_raw,
    raw,
    raw_point,
    raw_str,
    ref_forward,
    ref_jacobian,
    ref_mean_value,
    ref_taylor,
)

from .samples import F64

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")

SEEDS = st.integers(0, 2**32 - 1)
SCALES = (0.5, 2.0, 5.0, 20.0)
BOX_KINDS = ("grid", "tiny", "point", "large", "wide")
_MAX_EXAMPLES = 8


# --------------------------------------------------------------------------- cases
@dataclass
class Case:
    """A random network as ``(W, b, activation)`` triples, with caches of its reference
    values (the reference never changes under a mutation, so mutation tests reuse them)."""

    layers: list[Layer]
    label: str
    box_refs: dict[bytes, tuple[list[list[RawIv]], list[RawIv]]] = field(default_factory=dict)
    box_jacs: dict[bytes, list[list[RawIv]]] = field(default_factory=dict)
    point_refs: dict[bytes, tuple[list[RawIv], list[list[RawIv]] | None]] = field(
        default_factory=dict
    )

    @property
    def n_in(self) -> int:
        return int(self.layers[0][0].shape[1])

    def build(self) -> Network:
        """A fresh network (so monkeypatched build-time constants take effect)."""
        return mlp.build_network(self.layers)

    def box_ref(self, lo: F64, hi: F64) -> tuple[list[list[RawIv]], list[RawIv]]:
        key = lo.tobytes() + hi.tobytes()
        if key not in self.box_refs:
            box = [(raw(a), raw(b)) for a, b in zip(lo, hi, strict=True)]
            self.box_refs[key] = ref_forward(self.layers, box)
        return self.box_refs[key]

    def box_jac(self, lo: F64, hi: F64) -> list[list[RawIv]]:
        key = lo.tobytes() + hi.tobytes()
        if key not in self.box_jacs:
            self.box_jacs[key] = ref_jacobian(self.layers, self.box_ref(lo, hi)[0])
        return self.box_jacs[key]

    def point_ref(self, x: F64, *, jacobian: bool) -> tuple[list[RawIv], list[list[RawIv]] | None]:
        """Enclosures of the true value (and Jacobian) at the point ``x``."""
        key = x.tobytes()
        got = self.point_refs.get(key)
        if got is None or (jacobian and got[1] is None):
            pre, out = ref_forward(self.layers, [raw_point(float(v)) for v in x])
            jac = ref_jacobian(self.layers, pre) if jacobian else None
            got = (out, jac)
            self.point_refs[key] = got
        return got


def random_layers(
    rng: np.random.Generator,
    n_in: int,
    widths: Sequence[int],
    hidden: str | Sequence[str],
    *,
    n_out: int = 1,
    out_act: str = "identity",
    scale: float = 2.0,
) -> list[Layer]:
    """First layer ``W ~ N(0, scale²)``, ``b ~ N(0, 1)``; deeper layers ``N(0, 1/fan_in)``
    (×1.5), biases ``N(0, 0.3²)``; a few weights are exactly 0."""
    acts = [hidden] * len(widths) if isinstance(hidden, str) else list(hidden)
    sizes = [n_in, *widths, n_out]
    layers: list[Layer] = []
    for i, (a, b) in enumerate(itertools.pairwise(sizes)):
        sd = scale if i == 0 else 1.5 / np.sqrt(a)
        w = rng.normal(0.0, sd, (b, a))
        w[rng.uniform(size=w.shape) < 0.03] = 0.0
        bias = rng.normal(0.0, 1.0 if i == 0 else 0.3, b)
        layers.append((w, bias, acts[i] if i < len(widths) else out_act))
    return layers


def make_case(
    seed: int,
    n_in: int,
    widths: Sequence[int],
    hidden: str | Sequence[str],
    *,
    n_out: int = 1,
    out_act: str = "identity",
    scale: float = 2.0,
) -> Case:
    rng = np.random.default_rng(seed)
    layers = random_layers(rng, n_in, widths, hidden, n_out=n_out, out_act=out_act, scale=scale)
    label = f"seed={seed} {n_in}-{widths}-{n_out} {hidden}/{out_act} scale={scale}"
    return Case(layers, label)


def cancelling_case(
    seed: int,
    widths: Sequence[int],
    hidden: str | Sequence[str],
    *,
    bias_scale: float = 100.0,
    kinks: int = 0,
) -> tuple[Case, F64]:
    """A scalar network whose output nearly cancels at a point ``x0`` (returned, shape
    (1, n)): hidden biases ×``bias_scale`` and the output bias set to minus the float output
    at ``x0``. On point and tiny boxes at ``x0`` the true output is a few ulp of the large
    terms that cancel, so a bound that forgets a rounding error term misses it. ``kinks``
    first-layer neurons get a bias that puts their pre-activation within an ulp of 0 at
    ``x0`` (unstable ReLUs on tiny boxes)."""
    rng = np.random.default_rng(seed)
    layers = random_layers(rng, 3, widths, hidden)
    last = len(layers) - 1
    layers = [(w, b * (1.0 if i == last else bias_scale), a) for i, (w, b, a) in enumerate(layers)]
    x0 = rng.uniform(-1.0, 1.0, (1, 3))
    if kinks:
        w, b, a = layers[0]
        idx = rng.choice(w.shape[0], kinks, replace=False)
        b = b.copy()
        b[idx] = -(w[idx] @ x0[0])
        layers[0] = (w, b, a)
    y = mlp.forward_point(mlp.build_network(layers), x0)[0]
    w, b, a = layers[last]
    layers[last] = (w, b - y, a)
    return Case(layers, f"cancelling seed={seed} {widths} {hidden}"), x0


def cancelling_boxes(rng: np.random.Generator, x0: F64, n: int) -> tuple[F64, F64]:
    """The point ``x0`` and ``n − 1`` tiny boxes (half-widths 10⁻¹⁵..10⁻¹²) around it."""
    hw = np.concatenate([np.zeros((1, 3)), 10.0 ** rng.uniform(-15.0, -12.0, (n - 1, 3))])
    return x0 - hw, x0 + hw


def absorbing_sums(n_small: int, sign: float) -> F64:
    """Terms ``[1, s·0.4u, …, s·0.4u, −1]``: each small term is below half an ulp of the
    running float sum, so plain summation loses all of them (exact sum ``s·0.4u·n_small``)."""
    return np.array([1.0, *([sign * 0.4 * U] * n_small), -1.0])


def make_boxes(
    rng: np.random.Generator, n: int, n_in: int, kinds: Sequence[str] = BOX_KINDS
) -> tuple[F64, F64]:
    """``n`` boxes of shape (n, n_in), each of a random kind: ``grid`` (half-widths
    0.007–0.015, the checker's cells in network coordinates), ``tiny`` (10⁻¹⁵..10⁻⁹),
    ``point`` (lo = hi), ``large`` (|x| ≈ 10³, mixed widths) and ``wide`` (≈ 0.5)."""
    kind = rng.choice(np.array(kinds), n)
    c = rng.uniform(-1.0, 1.0, (n, n_in))
    hw = np.zeros((n, n_in))
    for k in dict.fromkeys(kinds):  # a fixed order: the draws must not depend on str hashing
        m = kind == k
        cnt = int(m.sum())
        if k == "grid":
            hw[m] = rng.uniform(0.007, 0.015, (cnt, n_in))
        elif k == "tiny":
            hw[m] = 10.0 ** rng.uniform(-15.0, -9.0, (cnt, n_in))
        elif k == "wide":
            hw[m] = rng.uniform(0.3, 0.6, (cnt, n_in))
        elif k == "large":
            c[m] = rng.choice([-1.0, 1.0], (cnt, n_in)) * 10.0 ** rng.uniform(2.7, 3.3, (cnt, n_in))
            pick = rng.integers(0, 3, (cnt, n_in))
            hw[m] = np.select(
                [pick == 0, pick == 1],
                [np.zeros((cnt, n_in)), 10.0 ** rng.uniform(-12.0, -9.0, (cnt, n_in))],
                default=rng.uniform(0.007, 0.015, (cnt, n_in)),
            )
    return c - hw, c + hw


def sample_points(
    rng: np.random.Generator, lo: F64, hi: F64, corners: int, interior: int
) -> list[F64]:
    """``corners`` random corners (distinct when possible) and ``interior`` random points."""
    n = lo.size
    out: list[F64] = []
    seen: set[bytes] = set()
    for _ in range(4 * corners):
        if len(out) >= corners:
            break
        x = np.where(rng.uniform(size=n) < 0.5, lo, hi)
        if x.tobytes() not in seen:
            seen.add(x.tobytes())
            out.append(x)
    for _ in range(interior):
        out.append(np.clip(lo + rng.uniform(size=n) * (hi - lo), lo, hi))
    return out


class Tally:
    """Counts violations and keeps the first few descriptions."""

    def __init__(self, examples: list[str] | None) -> None:
        self.count = 0
        self.examples = examples

    def check(self, ok: bool, message: Any) -> bool:
        if not ok:
            self.count += 1
            if self.examples is not None and len(self.examples) < _MAX_EXAMPLES:
                self.examples.append(message() if callable(message) else str(message))
        return ok


def _assert_sound(count: int, examples: list[str]) -> None:
    assert count == 0, f"{count} violations:\n" + "\n".join(examples)


# --------------------------------------------------------------------------- exact checks
def _fr(x: float) -> Fraction:
    return Fraction(float(x))


def check_affine(
    layer: AffineLayer, lo: F64, hi: F64, rho: float = 0.0, *, examples: list[str] | None = None
) -> int:
    """``affine_bounds`` against the exact range ``Σⱼ min/max(W*ᵢⱼ xⱼ) + bᵢ`` over the box and
    every ``W*`` with ``|W* − W| ≤ ρ|W|`` (Fractions)."""
    out_lo, out_hi = affine.affine_bounds(layer, lo, hi)
    tally = Tally(examples)
    w, b = layer.weight, layer.bias
    r = Fraction(rho)
    for k in range(lo.shape[0]):
        xs = [(_fr(lo[k, j]), _fr(hi[k, j])) for j in range(w.shape[1])]
        for i in range(w.shape[0]):
            e_lo = e_hi = _fr(b[i])
            for j, (xl, xh) in enumerate(xs):
                wf = _fr(w[i, j])
                ws = (wf - r * abs(wf), wf + r * abs(wf))
                ps = [a * x for a in ws for x in (xl, xh)]
                e_lo += min(ps)
                e_hi += max(ps)
            f_lo, f_hi = float(out_lo[k, i]), float(out_hi[k, i])
            tally.check(
                f_lo <= e_lo and e_hi <= f_hi,
                lambda k=k, i=i, f_lo=f_lo, f_hi=f_hi, e_lo=e_lo, e_hi=e_hi: (
                    f"affine row {k} out {i}: [{f_lo!r}, {f_hi!r}] misses "
                    f"[{float(e_lo)!r}, {float(e_hi)!r}] (exact)"
                ),
            )
    return tally.count


def _exact_dot_range(a_lo: F64, a_hi: F64, b_lo: F64, b_hi: F64) -> tuple[Fraction, Fraction]:
    lo = hi = Fraction(0)
    for al, ah, bl, bh in zip(a_lo, a_hi, b_lo, b_hi, strict=True):
        ps = [_fr(x) * _fr(y) for x in (al, ah) for y in (bl, bh)]
        lo += min(ps)
        hi += max(ps)
    return lo, hi


def check_dot(
    a_lo: F64, a_hi: F64, b_lo: F64, b_hi: F64, *, examples: list[str] | None = None
) -> int:
    """``dot_lower``/``dot_upper`` (rows of shape (N, n)) against the exact extremes of
    ``Σ aᵢ bᵢ``: the sums of the per-coordinate minima and maxima (Fractions)."""
    f_lo = affine.dot_lower(a_lo, a_hi, b_lo, b_hi)
    f_hi = affine.dot_upper(a_lo, a_hi, b_lo, b_hi)
    tally = Tally(examples)
    for k in range(a_lo.shape[0]):
        e_lo, e_hi = _exact_dot_range(a_lo[k], a_hi[k], b_lo[k], b_hi[k])
        lo_k, hi_k = float(f_lo[k]), float(f_hi[k])
        tally.check(
            lo_k <= e_lo and e_hi <= hi_k,
            lambda k=k, lo_k=lo_k, hi_k=hi_k, e_lo=e_lo, e_hi=e_hi: (
                f"dot row {k}: [{lo_k!r}, {hi_k!r}] misses [{float(e_lo)!r}, {float(e_hi)!r}]"
            ),
        )
    return tally.count


def check_linear_lower(coef: F64, lo: F64, hi: F64, *, examples: list[str] | None = None) -> int:
    """``linear_lower(coef (n, N, K), lo, hi (N, n))`` against the exact
    ``Σᵢ min(cᵢ loᵢ, cᵢ hiᵢ)`` (Fractions)."""
    got = affine.linear_lower(coef, lo, hi)
    tally = Tally(examples)
    n, rows, k_out = coef.shape
    for r in range(rows):
        for k in range(k_out):
            e = Fraction(0)
            for i in range(n):
                c = _fr(coef[i, r, k])
                e += min(c * _fr(lo[r, i]), c * _fr(hi[r, i]))
            g = float(got[r, k])
            tally.check(g <= e, lambda r=r, k=k, g=g, e=e: f"linear_lower[{r},{k}] = {g!r} > {e}")
    return tally.count


# --------------------------------------------------------------------------- network checks
def check_ibp(
    case: Case,
    lo: F64,
    hi: F64,
    rng: np.random.Generator,
    *,
    points: int = 2,
    examples: list[str] | None = None,
) -> int:
    """IBP pre-activations and output (``preactivation_bounds``, ``value_bounds``) contain the
    reference IBP over each box, and the output contains the true value at ``points`` points
    (corners first, then random)."""
    net = case.build()
    pre = mlp.preactivation_bounds(net, lo, hi)
    v_lo, v_hi = mlp.value_bounds(net, lo, hi)
    tally = Tally(examples)
    for k in range(lo.shape[0]):
        ref_pre, ref_out = case.box_ref(lo[k], hi[k])
        for li, (z_lo, z_hi) in enumerate(pre):
            for i, ref in enumerate(ref_pre[li]):
                tally.check(
                    encloses_raw(float(z_lo[k, i]), float(z_hi[k, i]), ref),
                    lambda k=k, li=li, i=i, ref=ref, z_lo=z_lo, z_hi=z_hi: (
                        f"{case.label} box {k} z[{li}][{i}] = "
                        f"[{z_lo[k, i]!r}, {z_hi[k, i]!r}] misses {raw_str(ref)}"
                    ),
                )
        for o, ref in enumerate(ref_out):
            tally.check(
                encloses_raw(float(v_lo[k, o]), float(v_hi[k, o]), ref),
                lambda k=k, o=o, ref=ref: (
                    f"{case.label} box {k} out[{o}] = [{v_lo[k, o]!r}, {v_hi[k, o]!r}] "
                    f"misses IBP reference {raw_str(ref)}"
                ),
            )
        _check_value_points(case, tally, "IBP", v_lo[k], v_hi[k], lo[k], hi[k], rng, points)
    return tally.count


def _check_value_points(
    case: Case,
    tally: Tally,
    what: str,
    f_lo: F64,
    f_hi: F64,
    lo: F64,
    hi: F64,
    rng: np.random.Generator,
    points: int,
) -> None:
    corners = (points + 1) // 2 if points > 1 else points
    for x in sample_points(rng, lo, hi, corners, points - corners):
        out, _ = case.point_ref(x, jacobian=False)
        for o, ref in enumerate(out):
            if not tally.check(
                encloses_raw(float(f_lo[o]), float(f_hi[o]), ref),
                lambda x=x, o=o, ref=ref: (
                    f"{case.label} {what} out[{o}] = [{f_lo[o]!r}, {f_hi[o]!r}] misses "
                    f"the value {raw_str(ref)} at {x.tolist()}"
                ),
            ):
                return


def _check_gradient_points(
    case: Case,
    tally: Tally,
    what: str,
    g_lo: F64,
    g_hi: F64,
    lo: F64,
    hi: F64,
    rng: np.random.Generator,
    points: int,
    corners: int,
) -> None:
    """``g_lo``/``g_hi`` of shape (out, in) must contain the Jacobian at the points."""
    for x in sample_points(rng, lo, hi, corners, points - corners):
        _, jac = case.point_ref(x, jacobian=True)
        assert jac is not None
        for o, row in enumerate(jac):
            for i, ref in enumerate(row):
                if not tally.check(
                    encloses_raw(float(g_lo[o, i]), float(g_hi[o, i]), ref),
                    lambda x=x, o=o, i=i, ref=ref: (
                        f"{case.label} {what} ∂out[{o}]/∂x[{i}] = "
                        f"[{g_lo[o, i]!r}, {g_hi[o, i]!r}] misses {raw_str(ref)} at {x.tolist()}"
                    ),
                ):
                    return


def check_jacobian(
    case: Case,
    lo: F64,
    hi: F64,
    rng: np.random.Generator,
    *,
    points: int = 2,
    examples: list[str] | None = None,
) -> int:
    """``jacobian_bounds`` (folded ``grad_layer`` for one-hidden scalar nets, forward mode
    otherwise) contains the reference forward-mode IBP Jacobian and the true Jacobian at
    ``points`` points of each box."""
    net = case.build()
    j_lo, j_hi = mlp.jacobian_bounds(net, lo, hi)
    tally = Tally(examples)
    for k in range(lo.shape[0]):
        ref = case.box_jac(lo[k], hi[k])
        for o, row in enumerate(ref):
            for i, r in enumerate(row):
                tally.check(
                    encloses_raw(float(j_lo[k, o, i]), float(j_hi[k, o, i]), r),
                    lambda k=k, o=o, i=i, r=r: (
                        f"{case.label} box {k} J[{o},{i}] = [{j_lo[k, o, i]!r}, "
                        f"{j_hi[k, o, i]!r}] misses IBP reference {raw_str(r)}"
                    ),
                )
        _check_gradient_points(
            case, tally, "IBP Jacobian", j_lo[k], j_hi[k], lo[k], hi[k], rng, points, points // 2
        )
    return tally.count


def check_taylor(
    case: Case,
    lo: F64,
    hi: F64,
    rng: np.random.Generator,
    *,
    points: int = 3,
    corners: int = 2,
    examples: list[str] | None = None,
) -> int:
    """Taylor-1 gradient (``gradient_bounds`` and ``value_and_gradient_bounds``), its
    mean-value value bound, and the cheap mean-value bound ``value_bounds_mean_value``
    contain the same formulas evaluated exactly (:func:`tests.reference.ref_taylor`, and
    ``B(c) ± mag(G_IBP)·r`` for the cheap form of tanh networks), and the true gradient /
    value at ``points`` points of each box (``corners`` of them corners, where the linear
    term's error is largest)."""
    model = taylor.TaylorModel.build(case.build())
    v_lo, v_hi, g_lo, g_hi = taylor.value_and_gradient_bounds(model, lo, hi)
    g2_lo, g2_hi = taylor.gradient_bounds(model, lo, hi)
    m_lo, m_hi = taylor.value_bounds_mean_value(model, lo, hi)
    tally = Tally(examples)
    tally.check(
        bool(np.array_equal(g_lo, g2_lo) and np.array_equal(g_hi, g2_hi)),
        "gradient_bounds differs from value_and_gradient_bounds",
    )
    centre = np.clip(0.5 * lo + 0.5 * hi, lo, hi)  # the formulas' expansion point
    cheap = case.layers[0][2] == "tanh"
    for k in range(lo.shape[0]):
        ref_g, ref_v = ref_taylor(case.layers, lo[k], hi[k], centre[k])
        if cheap:
            b_c = case.point_ref(centre[k], jacobian=False)[0][0]
            ref_m = ref_mean_value(b_c, case.box_jac(lo[k], hi[k])[0], lo[k], hi[k], centre[k])
        else:
            ref_m = ref_v  # value_bounds_mean_value falls back to the Taylor form
        for i, ref in enumerate(ref_g):
            tally.check(
                encloses_raw(float(g_lo[k, i]), float(g_hi[k, i]), ref),
                lambda k=k, i=i, ref=ref: (
                    f"{case.label} box {k} Taylor ∂B/∂x[{i}] = [{g_lo[k, i]!r}, "
                    f"{g_hi[k, i]!r}] misses the exact formula {raw_str(ref)}"
                ),
            )
        for what, a, b, ref in (("Taylor", v_lo, v_hi, ref_v), ("mean-value", m_lo, m_hi, ref_m)):
            tally.check(
                encloses_raw(float(a[k]), float(b[k]), ref),
                lambda k=k, what=what, a=a, b=b, ref=ref: (
                    f"{case.label} box {k} {what} value [{a[k]!r}, {b[k]!r}] misses the "
                    f"exact formula {raw_str(ref)}"
                ),
            )
        state = rng.bit_generator.state
        _check_gradient_points(
            case, tally, "Taylor gradient", g_lo[k][None], g_hi[k][None], lo[k], hi[k],
            rng, points, corners,
        )  # fmt: skip
        for what, a, b in (("Taylor value", v_lo, v_hi), ("mean-value value", m_lo, m_hi)):
            rng.bit_generator.state = state  # the same points as the gradient (cached)
            pts = sample_points(rng, lo[k], hi[k], corners, points - corners)
            for x in pts:
                out, _ = case.point_ref(x, jacobian=False)
                tally.check(
                    encloses_raw(float(a[k]), float(b[k]), out[0]),
                    lambda k=k, x=x, out=out, what=what, a=a, b=b: (
                        f"{case.label} {what} [{a[k]!r}, {b[k]!r}] misses the value "
                        f"{raw_str(out[0])} at {x.tolist()}"
                    ),
                )
    return tally.count


def check_crown(
    case: Case,
    lo: F64,
    hi: F64,
    rng: np.random.Generator,
    *,
    points: int = 3,
    examples: list[str] | None = None,
) -> int:
    """CROWN output bounds contain the true output at ``points`` points of each box (corners
    first) and are not wider than plain IBP (beyond an ulp-level slack)."""
    net = case.build()
    c_lo, c_hi = crown.output_bounds(crown.CrownModel.build(net), lo, hi)
    i_lo, i_hi = mlp.value_bounds(net, lo, hi)
    tally = Tally(examples)
    # the IBP CROWN intersects with runs on the tightened hidden boxes, where the rounded
    # midpoint may sit an ulp off the plain IBP's: allow that, not more
    slack = 1e-12 * (1.0 + np.maximum(np.abs(i_lo), np.abs(i_hi)))
    tally.check(
        bool(np.all(c_lo >= i_lo - slack) and np.all(c_hi <= i_hi + slack)),
        f"{case.label}: CROWN wider than IBP",
    )
    for k in range(lo.shape[0]):
        _check_value_points(case, tally, "CROWN", c_lo[k], c_hi[k], lo[k], hi[k], rng, points)
    return tally.count


# --------------------------------------------------------------------------- tests: exact
@settings(max_examples=10, deadline=None)
@given(seed=SEEDS, rho=st.sampled_from([0.0, 1.5 * U, 3.0 * U, 1e-3]))
def test_affine_contains_exact_range(seed: int, rho: float) -> None:
    rng = np.random.default_rng(seed)
    m, n = int(rng.integers(1, 9)), int(rng.integers(1, 7))
    w = rng.normal(0.0, float(rng.choice([0.5, 2.0, 20.0])), (m, n))
    w[rng.uniform(size=w.shape) < 0.1] = 0.0
    b = rng.normal(0.0, 1.0, m) * float(rng.choice([0.0, 1.0, 1e3]))
    lo, hi = make_boxes(rng, 24, n)
    examples: list[str] = []
    layer = AffineLayer.build(w, b, rel_uncertainty=rho)
    _assert_sound(check_affine(layer, lo, hi, rho, examples=examples), examples)


def test_affine_exact_cancellation_cases() -> None:
    """Hand-made ulp-level cases: cancelling terms, a bias far larger than the products,
    weights of very different magnitudes."""
    w = np.array([[1.0, -1.0, 1e-8], [3.0, 1e16, -1e16], [0.1, 0.2, 0.3]])
    b = np.array([0.0, 1.0, -0.6])
    x = np.array([[0.1, 0.1, 0.0], [1.0 / 3.0, 1.0, 1.0 + 2**-52], [1.0, 1.0, 1.0]])
    examples: list[str] = []
    count = check_affine(AffineLayer.build(w, b), x, x, examples=examples)
    count += check_affine(AffineLayer.build(w, b), x - 1e-12, x + 1e-12, examples=examples)
    _assert_sound(count, examples)


def _dot_operands(rng: np.random.Generator, rows: int, n: int) -> tuple[F64, F64, F64, F64]:
    """Interval vectors with cancellation: mixed signs, intervals straddling 0, points."""

    def one() -> tuple[F64, F64]:
        c = rng.normal(0.0, 1.0, (rows, n)) * 10.0 ** rng.uniform(-3, 3, (rows, 1))
        w = np.abs(c) * np.where(
            rng.uniform(size=(rows, n)) < 0.4, 0.0, 10.0 ** rng.uniform(-15, 0, (rows, n))
        )
        return c - w, c + w

    a_lo, a_hi = one()
    b_lo, b_hi = one()
    return a_lo, a_hi, b_lo, b_hi


@settings(max_examples=10, deadline=None)
@given(seed=SEEDS)
def test_dot_bounds_contain_exact_extremes(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 17))
    examples: list[str] = []
    _assert_sound(check_dot(*_dot_operands(rng, 40, n), examples=examples), examples)


def test_dot_is_sum_of_per_coordinate_minima() -> None:
    """a, b ∈ [−1, 1]²: the minimum −2 needs a different corner per coordinate; it is not the
    minimum over the four 'corner sums' Σ aᵢ bᵢ with all aᵢ at one end (which is 0 here for
    a = (lo, lo), b = (lo, hi), ...). Exactness near the answer shows the bound is tight."""
    a_lo, a_hi = np.array([[-1.0, -1.0]]), np.array([[1.0, 1.0]])
    b_lo, b_hi = np.array([[-1.0, 0.0]]), np.array([[1.0, 1.0]])
    lo = float(affine.dot_lower(a_lo, a_hi, b_lo, b_hi)[0])
    hi = float(affine.dot_upper(a_lo, a_hi, b_lo, b_hi)[0])
    assert -2.0 - 1e-12 < lo <= -2.0 and 2.0 <= hi < 2.0 + 1e-12


def absorbing_dot_operands() -> tuple[F64, F64, F64, F64]:
    """Rows of point vectors whose products are :func:`absorbing_sums` (a ≠ 1 scales them)."""
    rows = [absorbing_sums(k, s) for k in (6, 20, 60) for s in (1.0, -1.0)]
    n = max(r.size for r in rows)
    a = np.zeros((len(rows), n))
    for i, r in enumerate(rows):
        a[i, : r.size] = r * 3.0
    b = np.full_like(a, 1.0 / 3.0) * (1.0 + 2**-50)
    return a, a.copy(), b, b.copy()


def absorbing_linear_operands() -> tuple[F64, F64, F64]:
    """``linear_lower`` coefficients (n, N, K) from :func:`absorbing_sums`, on the point 1."""
    cols = [absorbing_sums(k, s) for k in (6, 20, 40) for s in (1.0, -1.0)]
    n = max(c.size for c in cols)
    coef = np.zeros((n, 2, len(cols)))
    for k, c in enumerate(cols):
        coef[: c.size, 0, k] = c
        coef[: c.size, 1, k] = -c
    x = np.ones((2, n))
    return coef, x, x.copy()


def test_dot_and_linear_lower_on_absorbed_terms() -> None:
    """Sums whose float evaluation loses every small term: only the γ error term keeps the
    bounds below the exact extremes."""
    examples: list[str] = []
    count = check_dot(*absorbing_dot_operands(), examples=examples)
    count += check_linear_lower(*absorbing_linear_operands(), examples=examples)
    _assert_sound(count, examples)


@settings(max_examples=8, deadline=None)
@given(seed=SEEDS)
def test_linear_lower_below_exact_minimum(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n, rows, k = int(rng.integers(1, 7)), 24, int(rng.integers(1, 5))
    coef = rng.normal(0.0, 1.0, (n, rows, k)) * 10.0 ** rng.uniform(-3, 3, (n, rows, k))
    lo, hi = make_boxes(rng, rows, n)
    examples: list[str] = []
    _assert_sound(check_linear_lower(coef, lo, hi, examples=examples), examples)


# --------------------------------------------------------------------------- tests: networks
_IBP_ARCHS = [
    # (widths, hidden activations, n_out, output activation)
    ((24,), "tanh", 1, "identity"),
    ((16,), "softplus", 2, "identity"),
    ((16,), "sigmoid", 1, "tanh"),
    ((12, 12), ("tanh", "square"), 1, "identity"),
    ((12, 10), "relu", 2, "tanh"),
    ((8, 8, 8), ("relu", "identity", "tanh"), 2, "identity"),
    ((8, 8, 6), ("square", "relu", "softplus"), 1, "identity"),
    ((10, 8, 8), "identity", 1, "identity"),
]


@pytest.mark.parametrize("scale", SCALES)
@pytest.mark.parametrize("arch", range(len(_IBP_ARCHS)))
def test_ibp_value_and_jacobian_contain_reference(arch: int, scale: float) -> None:
    widths, hidden, n_out, out_act = _IBP_ARCHS[arch]
    seed = 1000 * arch + int(scale * 10)
    case = make_case(seed, 3, widths, hidden, n_out=n_out, out_act=out_act, scale=scale)
    rng = np.random.default_rng(seed)
    lo, hi = make_boxes(rng, 10, 3)
    examples: list[str] = []
    count = check_ibp(case, lo, hi, rng, examples=examples)
    count += check_jacobian(case, lo, hi, rng, examples=examples)
    _assert_sound(count, examples)


@settings(max_examples=4, deadline=None)
@given(
    seed=SEEDS,
    scale=st.sampled_from(SCALES),
    act=st.sampled_from(["tanh", "sigmoid", "softplus", "square"]),
)
def test_one_hidden_layer_folded_jacobian(seed: int, scale: float, act: str) -> None:
    """The folded ``grad_layer`` path (one hidden layer, scalar identity output)."""
    case = make_case(seed, 3, (20,), act, scale=scale)
    assert case.build().grad_layer is not None
    rng = np.random.default_rng(seed)
    lo, hi = make_boxes(rng, 8, 3)
    examples: list[str] = []
    count = check_ibp(case, lo, hi, rng, points=1, examples=examples)
    count += check_jacobian(case, lo, hi, rng, examples=examples)
    _assert_sound(count, examples)


def test_wide_barrier_network() -> None:
    """The checker's barrier shape, 3 → 256 tanh → 1, on a few cells (γ for long sums)."""
    case = make_case(7, 3, (256,), "tanh", scale=2.0)
    rng = np.random.default_rng(7)
    lo, hi = make_boxes(rng, 5, 3, kinds=("grid", "point", "tiny", "large", "grid"))
    examples: list[str] = []
    count = check_ibp(case, lo, hi, rng, points=1, examples=examples)
    count += check_jacobian(case, lo, hi, rng, points=1, examples=examples)
    count += check_taylor(case, lo, hi, rng, points=2, corners=1, examples=examples)
    _assert_sound(count, examples)


@pytest.mark.parametrize("scale", SCALES)
@pytest.mark.parametrize("act", ["tanh", "sigmoid", "softplus", "square", "identity"])
def test_taylor_bounds_contain_true_values(act: str, scale: float) -> None:
    seed = 77 + int(scale * 10) + 7 * len(act)
    case = make_case(seed, 3, (16,), act, scale=scale)
    rng = np.random.default_rng(seed)
    lo, hi = make_boxes(rng, 10, 3)
    examples: list[str] = []
    _assert_sound(check_taylor(case, lo, hi, rng, examples=examples), examples)


_CROWN_ARCHS = [
    ((16,), "relu", 2, "identity"),
    ((12, 12), "relu", 2, "tanh"),
    ((10, 10, 8), ("relu", "identity", "relu"), 1, "identity"),
    ((12, 12), ("identity", "relu"), 2, "identity"),
]


@pytest.mark.parametrize("scale", SCALES)
@pytest.mark.parametrize("arch", range(len(_CROWN_ARCHS)))
def test_crown_bounds_contain_true_values(arch: int, scale: float) -> None:
    widths, hidden, n_out, out_act = _CROWN_ARCHS[arch]
    seed = 500 + 100 * arch + int(scale * 10)
    case = make_case(seed, 3, widths, hidden, n_out=n_out, out_act=out_act, scale=scale)
    rng = np.random.default_rng(seed)
    lo, hi = make_boxes(rng, 12, 3)
    examples: list[str] = []
    _assert_sound(check_crown(case, lo, hi, rng, examples=examples), examples)


@settings(max_examples=4, deadline=None)
@given(seed=SEEDS)
def test_crown_on_random_shapes(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n_in = int(rng.integers(1, 5))
    widths = tuple(int(w) for w in rng.integers(2, 12, int(rng.integers(1, 4))))
    scale = float(rng.choice(SCALES))
    case = make_case(seed, n_in, widths, "relu", n_out=int(rng.integers(1, 3)), scale=scale)
    lo, hi = make_boxes(rng, 8, n_in)
    examples: list[str] = []
    _assert_sound(check_crown(case, lo, hi, rng, examples=examples), examples)


@pytest.mark.parametrize(
    ("widths", "hidden"),
    [((16,), "relu"), ((12, 12), "relu"), ((8, 8, 8), ("relu", "identity", "relu")),
     ((12, 12), "identity")],
)  # fmt: skip
def test_crown_and_ibp_on_cancelling_outputs(widths: tuple[int, ...], hidden: Any) -> None:
    """Point and tiny boxes where the true output is at the edge of the bound (cancelling
    outputs, some with ReLUs at their kink): CROWN and IBP must still contain it."""
    examples: list[str] = []
    count = 0
    for seed in range(4):
        case, x0 = cancelling_case(seed, widths, hidden, kinks=2 * (seed % 2))
        rng = np.random.default_rng(seed)
        lo, hi = cancelling_boxes(rng, x0, 8)
        count += check_crown(case, lo, hi, rng, points=2, examples=examples)
        count += check_ibp(case, lo[:3], hi[:3], rng, points=1, examples=examples)
    _assert_sound(count, examples)


_HIDDEN = ["tanh", "sigmoid", "softplus", "square", "identity", "relu"]


@settings(max_examples=5, deadline=None)
@given(seed=SEEDS)
def test_ibp_on_random_shapes(seed: int) -> None:
    """IBP value and Jacobian for random input sizes, depths, widths and activations."""
    rng = np.random.default_rng(seed)
    n_in = int(rng.integers(1, 6))
    depth = int(rng.integers(1, 4))
    widths = tuple(int(w) for w in rng.integers(1, 9, depth))
    hidden = tuple(str(a) for a in rng.choice(_HIDDEN, depth))
    out_act = str(rng.choice(["identity", "tanh", "sigmoid"]))
    n_out = int(rng.integers(1, 3))
    scale = float(rng.choice(SCALES))
    case = make_case(seed, n_in, widths, hidden, n_out=n_out, out_act=out_act, scale=scale)
    lo, hi = make_boxes(rng, 6, n_in)
    examples: list[str] = []
    count = check_ibp(case, lo, hi, rng, examples=examples)
    count += check_jacobian(case, lo, hi, rng, examples=examples)
    _assert_sound(count, examples)


@settings(max_examples=5, deadline=None)
@given(seed=SEEDS)
def test_taylor_on_random_shapes(seed: int) -> None:
    """Taylor bounds for 1–4 inputs (the Hessian layer has n² rows) and random widths."""
    rng = np.random.default_rng(seed)
    n_in = int(rng.integers(1, 5))
    act = str(rng.choice(["tanh", "sigmoid", "softplus", "square"]))
    case = make_case(seed, n_in, (int(rng.integers(1, 13)),), act, scale=float(rng.choice(SCALES)))
    lo, hi = make_boxes(rng, 6, n_in)
    examples: list[str] = []
    _assert_sound(check_taylor(case, lo, hi, rng, examples=examples), examples)
