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

Scope: the continuous loop; a barrier with one hidden layer, a C² activation and one output;
an exact (float64) network or an analytic controller. Anything else returns None and the
interval bound stands alone.
"""

from __future__ import annotations

import numpy as np

from abfcert.check.problem import AnalyticPolicy, InputNormaliser, MLPPolicy, Problem
from abfcert.interval import affine_form as af
from abfcert.interval import chord
from abfcert.interval import elementary as iv
from abfcert.interval.activations import tanh_d1
from abfcert.interval.affine import dot_lower, dot_upper
from abfcert.interval.core import Interval, add, div, sub
from abfcert.interval.crown import CrownModel, output_linear_bounds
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


def _crown_form(model: CrownModel, x: af.Form, lo: F64, hi: F64) -> af.Form:
    """The network output as ``M x + [gap]``: CROWN's linear bounds ``L x + l ≤ z(x) ≤
    U x + u`` over the box, ``M = (L + U)/2`` (floats) and the gap the ranges of
    ``(L − M)·x + l`` and ``(U − M)·x + u`` over the box (interval dot products of the
    interval coefficients): so ``z(x) − M x`` lies in the gap wherever x is in the box."""
    lb = output_linear_bounds(model, lo, hi)
    m = 0.5 * lb.lower + 0.5 * lb.upper  # (N, out, n)
    d_lo = sub(Interval(lb.lower, lb.lower), Interval(m, m))
    d_hi = sub(Interval(lb.upper, lb.upper), Interval(m, m))
    n_out = m.shape[1]
    box_lo = np.broadcast_to(lo[:, None, :], m.shape)
    box_hi = np.broadcast_to(hi[:, None, :], m.shape)
    g_lo = down(dot_lower(d_lo.lo, d_lo.hi, box_lo, box_hi) + lb.lower_const)
    g_hi = up(dot_upper(d_hi.lo, d_hi.hi, box_lo, box_hi) + lb.upper_const)
    gap = Interval(np.where(np.isnan(g_lo), -np.inf, g_lo), np.where(np.isnan(g_hi), np.inf, g_hi))
    y = af.stack(
        [
            af.total([af.scale(x.column(i), _point(m[:, o, i])) for i in range(m.shape[2])])
            for o in range(n_out)
        ]
    )
    return af.collapse(Interval(y.c, y.c), Interval(y.a, y.a), add(y.e, gap))


def _policy_controls(p: Problem, v: af.Form, v_lo: F64, v_hi: F64) -> tuple[af.Form, bool]:
    """The controls before saturation, and whether they provably lie in [low, high] ⊆ U."""
    pol = p.policy
    if isinstance(pol, AnalyticPolicy):
        n = v.c.shape[1]
        outs = evaluate_forms(pol.program, [v.column(i) for i in range(n)])
        return af.stack(outs), False
    assert isinstance(pol, MLPPolicy)
    x = _normalised(v, pol.normaliser)
    if pol.crown is not None and pol.net.layers[-1].activation.name == "identity":
        y = _crown_form(pol.crown, x, *pol.normaliser.boxes(v_lo, v_hi))
    else:
        y = _network(pol.net, x)
    inside = False
    if pol.squash == "tanh":
        assert pol.low is not None and pol.high is not None
        t = af.apply(y, iv.tanh, tanh_d1, chord.TANH)
        half = Interval.of(0.5 * (pol.high - pol.low))
        half = Interval(np.nextafter(half.lo, -np.inf), np.nextafter(half.hi, np.inf))
        one = Interval.exact(1, pol.low.shape)
        y = af.shift(af.scale(af.shift(t, one), half[None, :]), Interval.of(pol.low)[None, :])
        inside = bool(np.all(pol.low >= p.control_lo) and np.all(pol.high <= p.control_hi))
    order = list(pol.order)
    cols = [order.index(j) for j in range(len(order))]
    return y.column(cols), inside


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


def lie_bounds(p: Problem, v_lo: F64, v_hi: F64) -> tuple[F64, F64] | None:
    """Bounds of L_f B over the variable boxes (rows), or None if :func:`supported` is false."""
    if not supported(p):
        return None
    v = af.from_box(v_lo, v_hi)
    g = _gradient(p, v.column(list(p.dim_columns)))
    u, inside = _policy_controls(p, v, v_lo, v_hi)
    u = _saturated(p, u, inside)
    n_s = len(p.states)
    ins = [v.column(i) for i in range(n_s)]
    ins += [u.column(j) for j in range(u.c.shape[1])]
    ins += [v.column(c) for c in p.disturbance_columns]
    f = evaluate_forms(p.f, ins)
    terms = [af.times(g.column(i), f[d]) for i, d in enumerate(p.f_dims)]
    r = af.range_of(af.total(terms))
    return r.lo, r.hi
