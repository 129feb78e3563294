"""The Lie-derivative bound in affine arithmetic (``Settings.lie_bound = "affine"``).

Over a leaf X with hidden states, disturbances and signals in their boxes, every variable
``v_k`` is the form ``m_k + r_k ε_k``. The barrier's gradient ``∇B(x)``, the controls
``sat(g(x, h, w, s))`` and the vector field ``f`` are then evaluated as affine forms in the
same symbols (:mod:`abfcert.interval.affine_form`), and

    L_f B(x) = Σ_i ∂B/∂x_i(x) · f_i(x, h, u, w)

as a form, whose range is the bound. Where the interval dot product of :mod:`.bounds` adds
the worst case of every term on its own, the form keeps the part of each factor that is linear
in the leaf's coordinates, so the terms' first-order variations cancel as they do in the
real function (on 5-D dynamic-bicycle cells the interval bound is 14× the sampled range of
L_f B). The result is sound on its own; the caller intersects it with the interval bound.

With ``Settings.monotone_controls`` the lower bound also uses the sign of ``∂(L_f B)/∂u_j``
over the leaf (an interval evaluation of ``∇B · ∂f/∂u_j``, the derivatives compiled once in
:attr:`Problem.control_derivatives`): where it is proved ≥ 0, ``L_f B`` at the controls of
CROWN's lower linear bound of the network is a lower bound of ``L_f B`` at the true ones, and
that substitute's form has no relaxation gap (the gap is the largest part of the width on
5-D leaves once the activations have chord forms). See :func:`lie_bounds`.

Scope: the continuous loop; a barrier with one hidden layer, a C² activation and one output;
an exact (float64) network or an analytic controller. Anything else returns None and the
interval bound stands alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abfcert.check.problem import AnalyticPolicy, InputNormaliser, MLPPolicy, Problem
from abfcert.interval import affine_form as af
from abfcert.interval import chord
from abfcert.interval import elementary as iv
from abfcert.interval.activations import tanh_d1
from abfcert.interval.affine import dot_lower, dot_upper
from abfcert.interval.core import Interval, add, div, sub
from abfcert.interval.crown import LinearBounds, output_linear_bounds
from abfcert.interval.form_program import evaluate_forms
from abfcert.interval.mlp import Network
from abfcert.interval.rounding import F64, down, up

SHAPES = {"tanh": chord.TANH}
"""Activations whose convexity is known, for their chord-slope forms."""
DERIVATIVE_SHAPES = {"tanh": chord.TANH_D1}
"""The same for the activations' derivatives (∇B's σ′)."""


def supported(p: Problem) -> bool:
    """Whether :func:`lie_bounds` bounds this problem (else it returns None)."""
    net = p.barrier.net
    ok_barrier = (
        net.one_hidden_scalar
        and net.grad_layer is not None
        and net.layers[0].activation.d2 is not None
    )
    ok_policy = isinstance(p.policy, AnalyticPolicy) or (
        isinstance(p.policy, MLPPolicy) and p.policy.float32 is None
    )
    return bool(ok_barrier and ok_policy and p.hold_dt is None)


def _point(x: F64) -> Interval:
    """The floats x as a point interval (one array as both bounds: the fast products)."""
    return Interval(x, x)


def _normalised(x: af.Form, norm: InputNormaliser) -> af.Form:
    cols = x.column(list(norm.columns))
    off = Interval(norm.offset[None, :], norm.offset[None, :])
    inv = div(Interval.exact(1, norm.scale.shape), Interval(norm.scale, norm.scale))
    return af.scale(af.shift(cols, -off), Interval(inv.lo[None, :], inv.hi[None, :]))


def _gradient(p: Problem, x_dims: af.Form) -> af.Form:
    """∇B in physical coordinates: ``(Σ_j w2_j σ′(z_j) W1_j:) / scale``."""
    bar = p.barrier
    layer = bar.net.layers[0]
    act = layer.activation
    assert act.d2 is not None and bar.net.grad_layer is not None
    z = af.linear(_normalised(x_dims, bar.normaliser), layer.affine, layer.linear)
    s = af.apply(z, act.d1, act.d2, DERIVATIVE_SHAPES.get(act.name))
    g_n = af.linear(s, bar.net.grad_layer, bar.net.grad_layer)
    sc = bar.normaliser.scale
    inv = div(Interval.exact(1, sc.shape), Interval(sc, sc))
    return af.scale(g_n, Interval(inv.lo[None, :], inv.hi[None, :]))


def _network(net: Network, x: af.Form) -> af.Form:
    for layer in net.layers:
        z = af.linear(x, layer.affine, layer.linear)
        act = layer.activation
        if act.name == "identity":
            x = z
        elif act.name == "relu":
            x = af.relu(z)
        elif act.name == "abs":
            x = af.constant(iv.abs_(af.range_of(z)), z.n_symbols)
        else:
            x = af.apply(z, act.value, act.d1, SHAPES.get(act.name))
    return x


def _times(x: af.Form, coef: F64) -> af.Form:
    """``coef·x`` (coef (N, out, n), floats) as a form of shape (N, out); the form's operations
    enclose the rounding of the products and sums."""
    n_out, n_in = coef.shape[1], coef.shape[2]
    return af.stack(
        [
            af.total([af.scale(x.column(i), _point(coef[:, o, i])) for i in range(n_in)])
            for o in range(n_out)
        ]
    )


def _linear(x: af.Form, coef: F64, const: F64) -> af.Form:
    """``coef·x + const`` (const (N, out), floats) as a form."""
    return af.shift(_times(x, coef), _point(const))


def _crown_form(x: af.Form, lb: LinearBounds, lo: F64, hi: F64) -> af.Form:
    """The network output as ``M x + [gap]``: CROWN's linear bounds ``L x + l ≤ z(x) ≤
    U x + u`` over the box, ``M = (L + U)/2`` (floats) and the gap the ranges of
    ``(L − M)·x + l`` and ``(U − M)·x + u`` over the box (interval dot products of the
    interval coefficients): so ``z(x) − M x`` lies in the gap wherever x is in the box."""
    m = 0.5 * lb.lower + 0.5 * lb.upper  # (N, out, n)
    d_lo = sub(Interval(lb.lower, lb.lower), Interval(m, m))
    d_hi = sub(Interval(lb.upper, lb.upper), Interval(m, m))
    box_lo = np.broadcast_to(lo[:, None, :], m.shape)
    box_hi = np.broadcast_to(hi[:, None, :], m.shape)
    g_lo = down(dot_lower(d_lo.lo, d_lo.hi, box_lo, box_hi) + lb.lower_const)
    g_hi = up(dot_upper(d_hi.lo, d_hi.hi, box_lo, box_hi) + lb.upper_const)
    gap = Interval(np.where(np.isnan(g_lo), -np.inf, g_lo), np.where(np.isnan(g_hi), np.inf, g_hi))
    y = _times(x, m)
    return af.collapse(Interval(y.c, y.c), Interval(y.a, y.a), add(y.e, gap))


@dataclass(frozen=True)
class Controls:
    """The controls before saturation as a form, and whether they provably lie in U; where
    CROWN bounds the network, also the network's input form and CROWN's linear bounds (for
    :func:`_bounding_controls`)."""

    u: af.Form
    inside: bool
    x: af.Form | None = None
    linear: LinearBounds | None = None


def _squashed(pol: MLPPolicy, y: af.Form) -> af.Form:
    """The network outputs to controls: the tanh squash onto [low, high] (monotone), and the
    control order."""
    if pol.squash == "tanh":
        assert pol.low is not None and pol.high is not None
        t = af.apply(y, iv.tanh, tanh_d1, chord.TANH)
        half = Interval.of(0.5 * (pol.high - pol.low))
        half = Interval(np.nextafter(half.lo, -np.inf), np.nextafter(half.hi, np.inf))
        one = Interval.exact(1, pol.low.shape)
        y = af.shift(af.scale(af.shift(t, one), half[None, :]), Interval.of(pol.low)[None, :])
    order = list(pol.order)
    return y.column([order.index(j) for j in range(len(order))])


def _policy_controls(
    p: Problem, v: af.Form, v_lo: F64, v_hi: F64, linear: LinearBounds | None = None
) -> Controls:
    """The controls (see :class:`Controls`); ``linear``: CROWN's linear bounds of the network
    over these boxes when already computed (the interval bound's pass), else computed here."""
    pol = p.policy
    if isinstance(pol, AnalyticPolicy):
        n = v.c.shape[1]
        outs = evaluate_forms(pol.program, [v.column(i) for i in range(n)])
        return Controls(af.stack(outs), False)
    assert isinstance(pol, MLPPolicy)
    x = _normalised(v, pol.normaliser)
    inside = False  # a tanh squash onto a sub-box of U: every control provably in U
    if pol.squash == "tanh" and pol.low is not None and pol.high is not None:
        inside = bool(np.all(pol.low >= p.control_lo) and np.all(pol.high <= p.control_hi))
    if pol.crown is not None and pol.net.layers[-1].activation.name == "identity":
        lo, hi = pol.normaliser.boxes(v_lo, v_hi)
        lb = output_linear_bounds(pol.crown, lo, hi) if linear is None else linear
        return Controls(_squashed(pol, _crown_form(x, lb, lo, hi)), inside, x, lb)
    return Controls(_squashed(pol, _network(pol.net, x)), inside)


def _bounding_controls(p: Problem, ctl: Controls, rows: np.ndarray) -> tuple[af.Form, af.Form]:
    """On the leaves ``rows``, the controls at CROWN's lower and upper linear bounds of the
    network, squashed and saturated like it: ``below ≤ sat(u) ≤ above`` at every point of
    the leaf (the squash and the saturation are monotone)."""
    assert ctl.x is not None and ctl.linear is not None and isinstance(p.policy, MLPPolicy)
    x, lb = ctl.x.take(rows), ctl.linear
    below = _linear(x, lb.lower[rows], lb.lower_const[rows])
    above = _linear(x, lb.upper[rows], lb.upper_const[rows])
    return (
        _saturated(p, _squashed(p.policy, below), ctl.inside),
        _saturated(p, _squashed(p.policy, above), ctl.inside),
    )


def _saturated(p: Problem, u: af.Form, inside: bool) -> af.Form:
    """``sat_U(u)``: the identity on values in U. If the controls provably lie in U (a tanh
    squash onto a sub-box of U), or the form's range does, the form stands; elsewhere the
    interval of the saturated range."""
    if inside:
        return u
    r = af.range_of(u)
    lo, hi = p.control_lo[None, :], p.control_hi[None, :]
    within = (r.lo >= lo) & (r.hi <= hi)
    if within.all():
        return u
    clipped = Interval(np.clip(r.lo, lo, hi), np.clip(r.hi, lo, hi))
    return af.where(within, u, af.constant(clipped, u.n_symbols))


def _lie_range(p: Problem, v: af.Form, g: af.Form, u: af.Form) -> Interval:
    """The range of ``Σ_i ∂B/∂x_i · f_i(x, h, u, w)`` with the controls' form u."""
    n_s = len(p.states)
    ins = [v.column(i) for i in range(n_s)]
    ins += [u.column(j) for j in range(u.c.shape[1])]
    ins += [v.column(c) for c in p.disturbance_columns]
    f = evaluate_forms(p.f, ins)
    return af.range_of(af.total([af.times(g.column(i), f[d]) for i, d in enumerate(p.f_dims)]))


def monotone_in_controls(
    p: Problem, v_lo: F64, v_hi: F64, grad: tuple[F64, F64], u_lo: F64, u_hi: F64
) -> tuple[np.ndarray, np.ndarray]:
    """Per leaf and control j, whether ``∂(L_f B)/∂u_j = Σ_i ∂B/∂x_i · ∂f_i/∂u_j`` is proved
    ≥ 0 (first mask) or ≤ 0 (second) at every point of the variable box with every control
    in ``[u_lo, u_hi]`` (``grad``: ∇B's bounds over the leaf). Needs
    ``p.control_derivatives``."""
    d = p.control_derivatives
    assert d is not None
    n_s, n_u = len(p.states), u_lo.shape[1]
    args = [Interval(v_lo[:, i], v_hi[:, i]) for i in range(n_s)]
    args += [Interval(u_lo[:, j], u_hi[:, j]) for j in range(n_u)]
    args += [Interval(v_lo[:, c], v_hi[:, c]) for c in p.disturbance_columns]
    outs = d.evaluate(args)
    fd = list(p.f_dims)
    rising, falling = [], []
    for j in range(n_u):
        col = [outs[j * n_s + i] for i in fd]
        d_lo = np.stack([o.lo for o in col], axis=1)
        d_hi = np.stack([o.hi for o in col], axis=1)
        with np.errstate(invalid="ignore"):
            rising.append(dot_lower(grad[0], grad[1], d_lo, d_hi) >= 0.0)  # NaN: False
            falling.append(dot_upper(grad[0], grad[1], d_lo, d_hi) <= 0.0)
    return np.stack(rising, axis=1), np.stack(falling, axis=1)


def _hull(forms: list[af.Form], lo: F64, hi: F64) -> tuple[F64, F64]:
    """The hull of the forms' ranges, clipped to [lo, hi] (the saturated values)."""
    ranges = [af.range_of(f) for f in forms]
    h_lo = np.minimum.reduce([r.lo for r in ranges])
    h_hi = np.maximum.reduce([r.hi for r in ranges])
    return np.clip(h_lo, lo, hi), np.clip(h_hi, lo, hi)


def lie_bounds(
    p: Problem,
    v_lo: F64,
    v_hi: F64,
    *,
    grad: tuple[F64, F64] | None = None,
    enough: float | None = None,
    linear: LinearBounds | None = None,
) -> tuple[F64, F64] | None:
    """Bounds of L_f B over the variable boxes (rows), or None if :func:`supported` is false.

    With ``grad`` (∇B's bounds over the leaves) the lower bound also uses monotonicity in the
    controls, on the leaves where the form's lower bound is not above ``enough`` (None: all).
    Where ``L_f B`` provably rises with u_j over the leaf (:func:`monotone_in_controls`, for
    every control value between sat(u) and its substitute), ``L_f B(x, u(x)) ≥
    L_f B(x, ũ(x))`` for ``ũ ≤ u``: ũ the controls of CROWN's lower linear bound of the
    network (its upper one where L_f B falls), whose form has no relaxation gap. The lower
    bound is the better of the two forms'; the upper bound is the plain form's. Every step
    after CROWN is elementwise over the leaves, so a leaf's bounds do not depend on which
    other leaves take it. ``linear``: the policy's CROWN linear bounds over these boxes, if
    the caller has them (see :func:`_policy_controls`)."""
    if not supported(p):
        return None
    v = af.from_box(v_lo, v_hi)
    g = _gradient(p, v.column(list(p.dim_columns)))
    ctl = _policy_controls(p, v, v_lo, v_hi, linear)
    u = _saturated(p, ctl.u, ctl.inside)
    r = _lie_range(p, v, g, u)
    if grad is None or ctl.linear is None or p.control_derivatives is None:
        return r.lo, r.hi
    rows = np.arange(v_lo.shape[0]) if enough is None else np.nonzero(~(r.lo > enough))[0]
    if rows.size == 0:
        return r.lo, r.hi
    below, above = _bounding_controls(p, ctl, rows)
    u_r = u.take(rows)
    u_lo, u_hi = _hull([u_r, below, above], p.control_lo[None, :], p.control_hi[None, :])
    v_lo_r, v_hi_r = v_lo[rows], v_hi[rows]
    rising, falling = monotone_in_controls(
        p, v_lo_r, v_hi_r, (grad[0][rows], grad[1][rows]), u_lo, u_hi
    )
    worst = af.where(rising, below, af.where(falling, above, u_r))
    low = r.lo.copy()
    low[rows] = np.fmax(r.lo[rows], _lie_range(p, v.take(rows), g.take(rows), worst).lo)
    return low, r.hi
