"""A sound enclosure of the sample-and-hold loop's flow over one control period.

The loop. At a sampling instant t_k the controller reads the state (and the observed signals)
and the environment applies ``u_k = sat_U(π(x_k, h_k, w_k, s_k))``, held constant on
``[t_k, t_k + Δt]``; meanwhile the state follows ``ẋ = f(x, u_k, w(t))`` for *any* measurable
disturbance ``w(t) ∈ W`` (the curvature may change inside a period), the hidden states
staying in their box H (the certificate's assumption, proved or not — it is recorded).

Given a box X over the domain dimensions and a box ``U_c ∋ u_k`` (the saturated controller
bounded over X × H × W × S), this module computes boxes ``T`` (the tube) and ``X⁺`` (the
endpoint) with, for every such solution starting in X,

    x(t) ∈ T for all t ∈ [0, Δt],        x(Δt) ∈ X⁺ ⊆ T.

Method (interval Picard iteration on m sub-periods ``[t_j, t_{j+1}]``, ``t_0 = 0``,
``t_m = Δt``, ``h_j = t_{j+1} − t_j`` enclosed by an outward-rounded interval):

1. *A-priori enclosure.* Find a box E with ``C := X_j + [0, h_j]·F(E) ⊆ E``, where
   ``F(E) = f(E × H, U_c, W)`` in outward-rounded interval arithmetic. Then every solution
   starting in X_j stays in C on the sub-period. Proof: the Picard operator
   ``(Px)(t) = x_j + ∫_{t_j}^t f(x(s), u, w(s)) ds`` maps the closed convex set of continuous
   curves with values in E into itself, because for such a curve the integral lies in
   ``(t − t_j)·F(E)`` componentwise (the integrand lies in the box F(E)), and
   ``(t − t_j)·F(E) ⊆ [0, h_j]·F(E)`` as an interval product (it is the hull of 0 and the
   end products). P is continuous and compact there (f is continuous and bounded on E), so
   by Schauder it has a fixed point, a solution in E; f is C¹ in x (the model is built from
   smooth functions, proved well defined on the domain), so the solution is unique and it is
   that fixed point. Its values satisfy ``x(t) = x_j + ∫ … ∈ C``. E is grown from
   ``X_j + [0, h_j]·F(X_j)`` by hulls with 10 % inflation until the test passes, at most
   ``PICARD_ITERATIONS`` times; a row where it never passes (or where a bound is not
   finite, e.g. f is unbounded because E left the domain) is reported as *failed*.
2. *Contraction.* The solution lies in C, so also in ``C ∩ (X_j + [0, h_j]·F(C))``. (F(C) of
   one sub-period seeds the next one's iteration; a seed only affects how fast it converges.)
3. *Monotonicity.* Where a component of F over that tube has one sign, ``f_i ≥ 0`` say, the
   component never decreases: ``x_i(t) = x_i(t_j) + ∫ f_i ≥ x_i(t_j) ≥ lo_i`` exactly, so the
   tube's lower bound is raised to ``lo_i`` (no rounding involved); likewise for ``f_i ≤ 0``.
   This keeps a state that does not move along a dimension exactly inside its cell there.
4. *Endpoint.* ``x(t_{j+1}) = x(t_j) + ∫ f ∈ X_j + h_j·F(C)`` (the solution stays in C),
   intersected with the tube T_j of 2–3. This is ``X_{j+1}``.

``T`` is the hull of the sub-period tubes; ``X⁺ = X_m``. Every interval operation is
outward-rounded (:mod:`abfcert.interval`), so the enclosures hold for the real-number flow,
not just for its floating-point imitation. The hidden coordinates are fixed to H throughout
(the assumption), so only the domain coordinates are enclosed.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from abfcert.check.bounds import f_bounds
from abfcert.check.problem import Problem
from abfcert.interval.core import Interval
from abfcert.interval.rounding import F64

PICARD_ITERATIONS = 10
INFLATION = 0.1
ABS_INFLATION = 1e-12  # relative to the domain's width per dimension


@dataclass(frozen=True)
class Step:
    """One-period enclosures per row: tube ``[tube_lo, tube_hi]`` and endpoint
    ``[end_lo, end_hi]`` over the domain dimensions; ``ok`` is False where no enclosure was
    proved (such rows must be treated as reaching anything)."""

    tube_lo: F64
    tube_hi: F64
    end_lo: F64
    end_hi: F64
    ok: np.ndarray


def sub_period_bounds(dt: float, m: int) -> tuple[F64, F64, list[float]]:
    """Sampling points ``t_0 = 0 < … < t_m = dt`` (floats) and outward enclosures
    ``[h_lo_j, h_hi_j] ∋ t_{j+1} − t_j`` (exact real differences)."""
    ts = [dt * j / m for j in range(m)] + [dt]
    pairs = list(itertools.pairwise(ts))
    if not all(b > a for a, b in pairs):
        raise ValueError("the sub-periods are too short for float64")
    # b − a is rounded to nearest: the exact difference lies within one ulp of it
    lo = np.array([np.nextafter(b - a, -np.inf) for a, b in pairs])
    hi = np.array([np.nextafter(b - a, np.inf) for a, b in pairs])
    return np.maximum(lo, 0.0), hi, ts


def _f_over(
    p: Problem, v_lo: F64, v_hi: F64, e_lo: F64, e_hi: F64, u_lo: F64, u_hi: F64
) -> Interval:
    """f over the domain dimensions for states in E (domain dims) × H, controls U_c, W."""
    w_lo, w_hi = v_lo.copy(), v_hi.copy()
    cols = list(p.dim_columns)
    w_lo[:, cols], w_hi[:, cols] = e_lo, e_hi
    f_lo, f_hi = f_bounds(p, w_lo, w_hi, u_lo, u_hi)
    fd = list(p.f_dims)
    return Interval(f_lo[:, fd], f_hi[:, fd])


def _inflate(c: Interval, scale: F64) -> tuple[F64, F64]:
    r = INFLATION * (c.hi - c.lo) + ABS_INFLATION * scale
    return c.lo - r, c.hi + r


def _sub_period(
    p: Problem,
    v_lo: F64,
    v_hi: F64,
    x: Interval,
    u_lo: F64,
    u_hi: F64,
    h: Interval,
    scale: F64,
    guess: Interval | None,
) -> tuple[Interval, Interval, np.ndarray, Interval]:
    """Tube, endpoint, success and f over the tube for one sub-period of length in ``h`` from
    the boxes ``x``. ``guess`` (f over the previous sub-period's tube) only seeds the Picard
    iteration; without it f over ``x`` does."""
    h0 = Interval(np.zeros_like(h.lo), h.hi)
    n = x.lo.shape[0]
    f0 = guess if guess is not None else _f_over(p, v_lo, v_hi, x.lo, x.hi, u_lo, u_hi)
    f0 = Interval(np.nan_to_num(f0.lo, nan=0.0), np.nan_to_num(f0.hi, nan=0.0))
    e_lo, e_hi = _inflate(x + h0 * f0, scale)
    ok = np.zeros(n, dtype=bool)
    tube_lo, tube_hi = np.empty_like(x.lo), np.empty_like(x.hi)
    todo = np.arange(n)
    for _ in range(PICARD_ITERATIONS):
        sel = todo
        f = _f_over(p, v_lo[sel], v_hi[sel], e_lo[sel], e_hi[sel], u_lo[sel], u_hi[sel])
        c = x[sel] + h0 * f
        inside = (c.lo >= e_lo[sel]).all(axis=1) & (c.hi <= e_hi[sel]).all(axis=1)
        inside &= np.isfinite(c.lo).all(axis=1) & np.isfinite(c.hi).all(axis=1)
        done = sel[inside]
        ok[done] = True
        tube_lo[done], tube_hi[done] = c.lo[inside], c.hi[inside]
        todo = sel[~inside]
        if todo.size == 0:
            break
        grow = Interval(
            np.minimum(e_lo[todo], c.lo[~inside]), np.maximum(e_hi[todo], c.hi[~inside])
        )
        g_lo, g_hi = _inflate(grow, scale)
        e_lo[todo], e_hi[todo] = g_lo, g_hi
    tube_lo[~ok], tube_hi[~ok] = -np.inf, np.inf
    # contraction, monotonicity and endpoint from f over the verified tube C, proved rows only
    good = np.flatnonzero(ok)
    end_lo, end_hi = np.full_like(x.lo, -np.inf), np.full_like(x.hi, np.inf)
    f_tube = Interval(np.full_like(x.lo, -np.inf), np.full_like(x.hi, np.inf))
    if good.size:
        t = Interval(tube_lo[good], tube_hi[good])
        ft = _f_over(p, v_lo[good], v_hi[good], t.lo, t.hi, u_lo[good], u_hi[good])
        c2 = x[good] + h0 * ft
        t_lo, t_hi = np.maximum(t.lo, c2.lo), np.minimum(t.hi, c2.hi)
        # monotonicity: a velocity of one sign over the tube moves the state one way only
        # (exact, no rounding: x_i(t) = x_i(t_j) + ∫ f_i ≥ x_i(t_j) when f_i ≥ 0)
        t_lo = np.where(ft.lo >= 0.0, np.maximum(t_lo, x.lo[good]), t_lo)
        t_hi = np.where(ft.hi <= 0.0, np.minimum(t_hi, x.hi[good]), t_hi)
        end = x[good] + h * ft
        tube_lo[good], tube_hi[good] = t_lo, t_hi
        end_lo[good] = np.maximum(end.lo, t_lo)
        end_hi[good] = np.minimum(end.hi, t_hi)
        f_tube.lo[good], f_tube.hi[good] = ft.lo, ft.hi
    ok &= np.isfinite(end_lo).all(axis=1) & np.isfinite(end_hi).all(axis=1)
    return Interval(tube_lo, tube_hi), Interval(end_lo, end_hi), ok, f_tube


def one_step(
    p: Problem,
    v_lo: F64,
    v_hi: F64,
    x_lo: F64,
    x_hi: F64,
    u_lo: F64,
    u_hi: F64,
    dt: float,
    substeps: int,
) -> Step:
    """Enclose one control period from the boxes ``[x_lo, x_hi]`` (rows, domain dims) with the
    held controls in ``[u_lo, u_hi]``; ``v_lo, v_hi`` are the rows' variable-table boxes (they
    supply H, W and the signals). See the module doc for the proof."""
    h_lo, h_hi, _ = sub_period_bounds(dt, substeps)
    scale = p.domain_hi - p.domain_lo
    x = Interval(x_lo.copy(), x_hi.copy())
    tube = Interval(x_lo.copy(), x_hi.copy())
    ok = np.ones(x_lo.shape[0], dtype=bool)
    guess: Interval | None = None
    for j in range(substeps):
        h = Interval(np.full(1, h_lo[j]), np.full(1, h_hi[j]))
        t, x, ok_j, guess = _sub_period(p, v_lo, v_hi, x, u_lo, u_hi, h, scale, guess)
        ok &= ok_j
        tube = Interval(np.minimum(tube.lo, t.lo), np.maximum(tube.hi, t.hi))
        x = Interval(np.where(ok[:, None], x.lo, x_lo), np.where(ok[:, None], x.hi, x_hi))
    end_lo = np.where(ok[:, None], x.lo, -np.inf)
    end_hi = np.where(ok[:, None], x.hi, np.inf)
    tube_lo = np.where(ok[:, None], tube.lo, -np.inf)
    tube_hi = np.where(ok[:, None], tube.hi, np.inf)
    return Step(tube_lo, tube_hi, end_lo, end_hi, ok)
