"""Per-leaf sound bounds: barrier value and gradient, controls, f, and the Lie derivative.

For a leaf X (a box over the domain dimensions), every hidden state in H, every disturbance
in W and every signal in its interval,

    L_f B(x) = Σ_i ∂B/∂x_i(x) · f_i(x, h, sat_U(g(x, h, w, s)), w)  ≥  Σ_i min(G_i × F_i),

the interval dot product (sum of per-coordinate minima) of the gradient enclosure G over X with
the enclosure F of f over X × H × W, the controls bounded through the controller over
X × H × W × S and saturated to the actuator box U exactly as the environment clips.
All computations run on fixed row batches (see :mod:`abfcert.interval.batching`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abfcert.check import lie_form
from abfcert.check.problem import MLPPolicy, Problem
from abfcert.interval.affine import dot_lower, dot_upper
from abfcert.interval.batching import map_fixed_batches
from abfcert.interval.core import Interval
from abfcert.interval.crown import LinearBounds
from abfcert.interval.rounding import F64


def variable_boxes(
    p: Problem, lo: F64, hi: F64, w: tuple[F64, F64] | None = None
) -> tuple[F64, F64]:
    """The variable-table box for each leaf: the leaf on the domain dims, defaults elsewhere;
    ``w`` (per leaf, over ``p.disturbance_columns``) replaces the disturbances' boxes by
    sub-boxes of them (a leaf of a refinement that splits W too)."""
    n = lo.shape[0]
    v_lo = np.broadcast_to(p.var_lo, (n, p.var_lo.size)).copy()
    v_hi = np.broadcast_to(p.var_hi, (n, p.var_hi.size)).copy()
    cols = list(p.dim_columns)
    v_lo[:, cols] = lo
    v_hi[:, cols] = hi
    if w is not None:
        wc = list(p.disturbance_columns)
        v_lo[:, wc] = w[0]
        v_hi[:, wc] = w[1]
    return v_lo, v_hi


def disturbance_boxes(p: Problem, n: int) -> tuple[F64, F64]:
    """The whole disturbance box W for each of ``n`` leaves, shape (n, q)."""
    wc = list(p.disturbance_columns)
    return (
        np.broadcast_to(p.var_lo[wc], (n, len(wc))).copy(),
        np.broadcast_to(p.var_hi[wc], (n, len(wc))).copy(),
    )


def control_bounds(
    p: Problem, v_lo: F64, v_hi: F64, *, tight: bool = True, float32_error: F64 | None = None
) -> tuple[F64, F64]:
    """Controls over the variable boxes, saturated to U (saturation is monotone);
    ``float32_error`` reuses a float32 controller's error bound over containing boxes."""
    if float32_error is not None and isinstance(p.policy, MLPPolicy):
        u_lo, u_hi = p.policy.bounds(v_lo, v_hi, tight=tight, float32_error=float32_error)
    else:
        u_lo, u_hi = p.policy.bounds(v_lo, v_hi, tight=tight)
    return _saturated(p, u_lo, u_hi)


def _saturated(p: Problem, u_lo: F64, u_hi: F64) -> tuple[F64, F64]:
    """Control bounds saturated to U (an unknown bound: U's)."""
    u_lo = np.clip(u_lo, p.control_lo, p.control_hi)
    u_hi = np.clip(u_hi, p.control_lo, p.control_hi)
    u_lo = np.where(np.isnan(u_lo), p.control_lo, u_lo)
    u_hi = np.where(np.isnan(u_hi), p.control_hi, u_hi)
    return u_lo, u_hi


def f_bounds(p: Problem, v_lo: F64, v_hi: F64, u_lo: F64, u_hi: F64) -> tuple[F64, F64]:
    """Enclosure of every component of f, shape (N, n_states)."""
    n_s = len(p.states)
    args = [Interval(v_lo[:, i], v_hi[:, i]) for i in range(n_s)]
    args += [Interval(u_lo[:, j], u_hi[:, j]) for j in range(u_lo.shape[1])]
    args += [Interval(v_lo[:, c], v_hi[:, c]) for c in p.disturbance_columns]
    outs = p.f.evaluate(args)
    return np.stack([o.lo for o in outs], axis=1), np.stack([o.hi for o in outs], axis=1)


@dataclass(frozen=True)
class LeafBounds:
    b_lo: F64
    b_hi: F64
    g_lo: F64
    g_hi: F64
    lie_lo: F64
    lie_hi: F64
    # sample-and-hold: each leaf's enclosure of its hold period's states (n, n_states); a
    # sub-leaf starts its own contraction from it (see :func:`held_enclosure`)
    e_lo: F64 | None = None
    e_hi: F64 | None = None
    e32: F64 | None = None  # a float32 controller's error bound over a box containing it


CONTRACTIONS = 8
CONTRACTION_GAIN = 0.01
"""A leaf stops contracting once an iteration shrinks its enclosure's summed width by less than
this share (each further one is sound, and adds little)."""


def held_state_boxes(p: Problem, v_lo: F64, v_hi: F64, dt: float) -> tuple[F64, F64]:
    """The boxes of :func:`held_enclosure` without the float32 error."""
    e_lo, e_hi, _ = held_enclosure(p, v_lo, v_hi, dt)
    return e_lo, e_hi


def held_enclosure(
    p: Problem,
    v_lo: F64,
    v_hi: F64,
    dt: float,
    start: tuple[F64, F64] | None = None,
    start_e32: F64 | None = None,
) -> tuple[F64, F64, F64 | None]:
    """Sample-and-hold: an enclosure ``E`` of every state of the current hold period before a
    state of the boxes ``X`` (the variable boxes ``v``), so that the held control lies in
    ``sat(π(E))``.

    Why it is sound. Let a trajectory of the held loop start in ``{B ≥ 0}`` and reach ``X`` at
    time ``t``, its first exit. Its control on ``[t_k, t]`` is ``u_k = sat(π(x(t_k)))`` with
    ``t − t_k ≤ Δt``, and every state of that period lies in ``{B ≥ 0} ⊆ D`` (before the
    first exit), hidden states in H (proved or assumed). For ``s ∈ [t_k, t]``,
    ``x(s) = x(t) − ∫_s^t f(x(σ), u_k, w(σ)) dσ ∈ X − [0, Δt]·F`` whenever F encloses f over the
    period's states, ``u_k`` and W (a box is convex, so the integral's mean stays in it). So

    * ``E₀ = D ∩ (X − [0, Δt]·f(D, U, W))`` encloses the period (a velocity bound), and
    * if ``E_n`` does, then ``x(t_k) ∈ E_n``, ``u_k ∈ sat(π(E_n))``, and
      ``E_{n+1} = E_n ∩ (X − [0, Δt]·f(E_n, sat(π(E_n)), W))`` does too.

    The contraction keeps the held control's range the policy's over the states it can come
    from, not the whole actuator box (a Picard test over U grows with U). Every step is an
    outward-rounded interval operation; the result is intersected with D × H.

    ``start`` (per row, over the states) replaces D in E₀ by an enclosure already proved for a
    box containing X — a refined leaf's parent: a trajectory reaching X at ``t`` is in the
    parent box at ``t``, so its period's states lie in the parent's enclosure, and the float32
    error bound over the parent's ``E₀`` (``start_e32``) holds over every enclosure contracted
    from it. Also returned:
    a float32 controller's output error bound over ``E₀``, valid over every ``E_n ⊆ E₀``
    (None for an exact controller)."""
    n_s = len(p.states)
    n = v_lo.shape[0]
    d_lo, d_hi = p.var_lo[:n_s], p.var_hi[:n_s]
    x = Interval(v_lo[:, :n_s], v_hi[:, :n_s])
    back = Interval.of(0.0, dt)

    def period(e_lo: F64, e_hi: F64, u_lo: F64, u_hi: F64, rows: np.ndarray) -> tuple[F64, F64]:
        w_lo, w_hi = v_lo[rows].copy(), v_hi[rows].copy()
        w_lo[:, :n_s], w_hi[:, :n_s] = e_lo, e_hi
        f_lo, f_hi = f_bounds(p, w_lo, w_hi, u_lo, u_hi)
        c = Interval(x.lo[rows], x.hi[rows]) - back * Interval(f_lo, f_hi)
        return np.maximum(e_lo, c.lo), np.minimum(e_hi, c.hi)  # NaN bounds: nothing contracts

    if start is None:
        e_lo = np.broadcast_to(d_lo, (n, n_s)).copy()
        e_hi = np.broadcast_to(d_hi, (n, n_s)).copy()
    else:
        e_lo, e_hi = start[0].copy(), start[1].copy()
    every = np.arange(n)
    u_shape = (n, p.control_lo.size)
    e_lo, e_hi = period(
        e_lo,
        e_hi,
        np.broadcast_to(p.control_lo, u_shape),
        np.broadcast_to(p.control_hi, u_shape),
        every,
    )
    rows = np.arange(n)  # the leaves still contracting by more than CONTRACTION_GAIN
    e32 = start_e32  # a float32 controller's error over E₀ bounds it over every E_n ⊆ E₀
    if e32 is None and isinstance(p.policy, MLPPolicy) and p.policy.float32 is not None:
        c_lo, c_hi = v_lo.copy(), v_hi.copy()
        c_lo[:, :n_s], c_hi[:, :n_s] = e_lo, e_hi
        e32 = p.policy.float32_error(c_lo, c_hi)
    for _ in range(CONTRACTIONS):
        c_lo, c_hi = v_lo[rows].copy(), v_hi[rows].copy()
        c_lo[:, :n_s], c_hi[:, :n_s] = e_lo[rows], e_hi[rows]
        u_lo, u_hi = control_bounds(p, c_lo, c_hi, float32_error=None if e32 is None else e32[rows])
        new_lo, new_hi = period(e_lo[rows], e_hi[rows], u_lo, u_hi, rows)
        before = (e_hi[rows] - e_lo[rows]).sum(axis=1)
        e_lo[rows], e_hi[rows] = new_lo, new_hi
        gain = before - (new_hi - new_lo).sum(axis=1)
        rows = rows[gain > CONTRACTION_GAIN * before]  # NaN gains stop too
        if rows.size == 0:
            break
    # NaN (an overflowed f) contracts nothing: fall back to the domain, which always holds
    e_lo = np.where(np.isnan(e_lo), d_lo, e_lo)
    e_hi = np.where(np.isnan(e_hi), d_hi, e_hi)
    out_lo, out_hi = v_lo.copy(), v_hi.copy()
    out_lo[:, :n_s], out_hi[:, :n_s] = e_lo, e_hi
    return out_lo, out_hi, e32


def _leaf_bounds_rows(
    p: Problem, tight: bool, linear: bool, lo: F64, hi: F64, w_lo: F64, w_hi: F64, *start: F64
) -> tuple[F64, ...]:
    """The leaves' bounds (LeafBounds' fields in order); with ``linear`` (continuous loop, a
    policy with :attr:`MLPPolicy.linear`) then also the policy's CROWN linear bounds, from the
    CROWN pass that bounds the controls, for the affine form (LinearBounds' fields)."""
    b_lo, b_hi, g_lo, g_hi = p.barrier.value_and_gradient_bounds(lo, hi, tight=tight)
    v_lo, v_hi = variable_boxes(p, lo, hi, (w_lo, w_hi))
    held: tuple[F64, ...] = ()
    if p.hold_dt is not None:  # the held control was computed up to dt earlier
        s = (start[0], start[1]) if start else None
        s32 = start[2] if len(start) > 2 and start[2].shape[1] else None
        e_lo, e_hi, e32 = held_enclosure(p, v_lo, v_hi, p.hold_dt, s, s32)
        u_lo, u_hi = control_bounds(p, e_lo, e_hi, tight=tight, float32_error=e32)
        n_s = len(p.states)
        e32_out = np.empty((lo.shape[0], 0)) if e32 is None else e32
        held = (e_lo[:, :n_s], e_hi[:, :n_s], e32_out)
    elif linear:
        assert isinstance(p.policy, MLPPolicy)
        u_lo, u_hi, lin = p.policy.bounds_and_linear(v_lo, v_hi)
        u_lo, u_hi = _saturated(p, u_lo, u_hi)
        held = tuple(getattr(lin, f) for f in LinearBounds.__dataclass_fields__)
    else:
        u_lo, u_hi = control_bounds(p, v_lo, v_hi, tight=tight)
    f_lo, f_hi = f_bounds(p, v_lo, v_hi, u_lo, u_hi)
    fd = list(p.f_dims)
    lie_lo = dot_lower(g_lo, g_hi, f_lo[:, fd], f_hi[:, fd])
    lie_hi = dot_upper(g_lo, g_hi, f_lo[:, fd], f_hi[:, fd])
    return b_lo, b_hi, g_lo, g_hi, lie_lo, lie_hi, *held


def _tighten_lie(
    p: Problem,
    lo: F64,
    hi: F64,
    w: tuple[F64, F64],
    lb: LeafBounds,
    enough: float | None,
    monotone: bool,
    linear: LinearBounds | None,
) -> None:
    """Intersect the Lie bounds with the affine form's (both enclose L_f B), on the leaves where
    that can change whether the lower bound exceeds ``enough``: not already above it, and an
    upper bound above it (None: on every leaf). The form runs on fixed row batches of those
    leaves, so a leaf's bounds depend on that leaf only."""
    open_ = np.ones(lo.shape[0], dtype=bool)
    if enough is not None:
        open_ = ~(lb.lie_lo > enough) & ~(lb.lie_hi <= enough)
    rows = np.nonzero(open_)[0]
    if rows.size == 0:
        return
    v_lo, v_hi = variable_boxes(p, lo[rows], hi[rows], (w[0][rows], w[1][rows]))

    fields = list(LinearBounds.__dataclass_fields__) if linear is not None else []

    def form(a: F64, b: F64, *more: F64) -> tuple[F64, F64]:
        lin = LinearBounds(*more[: len(fields)]) if fields else None
        grad = more[len(fields) :]
        g = (grad[0], grad[1]) if grad else None
        out = lie_form.lie_bounds(p, a, b, grad=g, enough=enough, linear=lin)
        assert out is not None
        return out

    lin_rows = [getattr(linear, k)[rows] for k in fields]
    g = [lb.g_lo[rows], lb.g_hi[rows]] if monotone else []
    f_lo, f_hi = map_fixed_batches(form, [v_lo, v_hi, *lin_rows, *g])
    lb.lie_lo[rows] = np.fmax(lb.lie_lo[rows], f_lo)
    lb.lie_hi[rows] = np.fmin(lb.lie_hi[rows], f_hi)


def leaf_bounds(
    p: Problem,
    lo: F64,
    hi: F64,
    *,
    tight: bool = True,
    start: tuple[F64, F64, F64] | None = None,
    lie: str = "interval",
    enough: float | None = None,
    disturbances: tuple[F64, F64] | None = None,
    monotone: bool = False,
) -> LeafBounds:
    """Barrier, gradient and Lie-derivative bounds over each leaf (rows of lo/hi); in the
    sample-and-hold loop also each leaf's hold-period enclosure, contracted from ``start``
    (the enclosures of boxes containing the leaves, and their float32 error bounds: (n, 0) for
    an exact controller) when given, else from D. ``lie = "affine"`` intersects the Lie bound
    with its affine-arithmetic form (:mod:`abfcert.check.lie_form`) where that applies, on the
    leaves whose interval lower bound is not above ``enough`` (None: on all). ``disturbances``
    (per leaf, over ``p.disturbance_columns``) bounds over sub-boxes of W instead of W.
    ``monotone`` lets the affine form's lower bound use the monotonicity in the controls
    (:func:`abfcert.check.lie_form.lie_bounds` with ∇B's bounds)."""
    if lo.shape[0] == 0:
        e = np.empty(0)
        g = np.empty((0, lo.shape[1]))
        held = np.empty((0, len(p.states)))
        e32 = np.empty((0, 0))
        return LeafBounds(e, e, g, g, e, e, *((held, held, e32) if p.hold_dt is not None else ()))
    w = disturbances if disturbances is not None else disturbance_boxes(p, lo.shape[0])
    arrays = [lo, hi, *w, *(start or ())]
    affine = lie == "affine" and lie_form.supported(p)
    linear = affine and tight and isinstance(p.policy, MLPPolicy) and p.policy.linear
    out = map_fixed_batches(lambda a, b, *s: _leaf_bounds_rows(p, tight, linear, a, b, *s), arrays)
    n = len(LinearBounds.__dataclass_fields__)
    lin = LinearBounds(*out[-n:]) if linear else None
    lb = LeafBounds(*(out[:-n] if linear else out))
    if affine:
        _tighten_lie(p, lo, hi, w, lb, enough, monotone, lin)
    return lb


def gradient_bounds(p: Problem, lo: F64, hi: F64, *, tight: bool = True) -> tuple[F64, F64]:
    """∇B bounds over each leaf, exactly as :func:`leaf_bounds` computes them (the same
    fixed row batches), without bounding f — the sampled mode estimates f from transitions,
    and its controller may be one nothing can bound (external)."""
    if lo.shape[0] == 0:
        g = np.empty((0, lo.shape[1]))
        return g, g

    def rows(a: F64, b: F64) -> tuple[F64, F64]:
        _, _, g_lo, g_hi = p.barrier.value_and_gradient_bounds(a, b, tight=tight)
        return g_lo, g_hi

    g_lo, g_hi = map_fixed_batches(rows, [lo, hi])
    return g_lo, g_hi


def value_bounds(p: Problem, lo: F64, hi: F64, *, tight: bool = True) -> tuple[F64, F64]:
    """Barrier value bounds over each leaf, by a cascade of sound methods, each intersected
    with the previous: IBP everywhere (exact for square activations, and the reference for
    the monotonicity of ``tight``); then, where the bounds still contain 0, the cheap
    mean-value form; then the Taylor mean-value form. Every pass runs on fixed row batches,
    so a leaf's bounds depend on that leaf only."""
    if lo.shape[0] == 0:
        return np.empty(0), np.empty(0)
    b_lo, b_hi = map_fixed_batches(
        lambda a, b: p.barrier.value_bounds(a, b, method="ibp"), [lo, hi]
    )
    if tight and p.barrier.taylor is not None:
        for method in ("mean_value", "taylor"):
            open_ = np.nonzero((b_lo <= 0.0) & (b_hi >= 0.0))[0]
            if open_.size == 0:
                break
            t_lo, t_hi = map_fixed_batches(
                lambda a, b, m=method: p.barrier.value_bounds(a, b, method=m),
                [lo[open_], hi[open_]],
            )
            b_lo[open_] = np.maximum(b_lo[open_], t_lo)
            b_hi[open_] = np.minimum(b_hi[open_], t_hi)
    return b_lo, b_hi


def point_value_bounds(p: Problem, x: F64) -> tuple[F64, F64]:
    """Interval evaluation of B at points (degenerate boxes): sign proofs use these."""
    return value_bounds(p, x, x, tight=False)
