"""Counterexample search and **proven violations** (local exits from {B ≥ 0}).

For an undecided leaf the search (plain floats, never trusted) locates a root of B by bisection
along a segment between two points of opposite sign, fixes every disturbance, hidden state and
signal to one admissible value (the one that makes L_f B smallest there), and takes a few
projected-gradient steps on L_f B restricted to B = 0.

A witness is then *proved* in interval arithmetic: a box W around the point, inside the leaf,
with two points p⁻, p⁺ ∈ W where interval evaluation gives B(p⁻) < 0 < B(p⁺) (so B has a zero
in W on the segment), and the interval upper bound of L_f B over all of W, with the fixed
values, below 0. Then some x ∈ W has B(x) = 0 and L_f B(x) < 0: for that constant disturbance
the continuous-loop trajectory from x leaves {B ≥ 0} immediately.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abfcert.check.bounds import control_bounds, f_bounds, point_value_bounds
from abfcert.check.problem import Problem
from abfcert.check.zeros import probe_points
from abfcert.interval.affine import dot_upper
from abfcert.interval.batching import map_fixed_batches
from abfcert.interval.rounding import F64

BISECTION_STEPS = 60
DESCENT_STEPS = 6


@dataclass(frozen=True)
class Witnesses:
    """Per searched leaf: whether a violation was proved, and its evidence."""

    proved: np.ndarray  # bool (N,)
    box_lo: F64  # (N, d)
    box_hi: F64
    p_minus: F64  # (N, d)
    p_plus: F64
    fixed: F64  # (N, V) the full variable vector (domain columns hold the point)
    lie_upper: F64  # (N,)

    def take(self, rows: np.ndarray) -> Witnesses:
        return Witnesses(*(getattr(self, f)[rows] for f in Witnesses.__dataclass_fields__))

    @staticmethod
    def concat(parts: list[Witnesses]) -> Witnesses:
        return Witnesses(
            *(
                np.concatenate([getattr(w, f) for w in parts])
                for f in Witnesses.__dataclass_fields__
            )
        )


def _point_vars(p: Problem, x: F64, fixed: F64) -> F64:
    v = fixed.copy()
    v[:, list(p.dim_columns)] = x
    return v


def lie_points(p: Problem, x: F64, fixed: F64) -> F64:
    """Float L_f B at points, with the non-domain variables at ``fixed``."""
    v = _point_vars(p, x, fixed)
    u = np.clip(p.policy.points(v), p.control_lo, p.control_hi)
    n_s = len(p.states)
    args = [v[:, i] for i in range(n_s)] + [u[:, j] for j in range(u.shape[1])]
    args += [v[:, c] for c in p.disturbance_columns]
    f = np.stack(p.f.evaluate_point(args), axis=1)[:, list(p.f_dims)]
    g = p.barrier.gradient_points(x)
    return (g * f).sum(axis=1)  # type: ignore[no-any-return]


def lie_upper_fixed(p: Problem, lo: F64, hi: F64, fixed: F64, *, tight: bool = True) -> F64:
    """Sound upper bound of L_f B over each box with the non-domain variables fixed."""

    def rows(a: F64, b: F64, fx: F64) -> tuple[F64]:
        _, _, g_lo, g_hi = p.barrier.value_and_gradient_bounds(a, b, tight=tight)
        v_lo, v_hi = fx.copy(), fx.copy()
        cols = list(p.dim_columns)
        v_lo[:, cols], v_hi[:, cols] = a, b
        u_lo, u_hi = control_bounds(p, v_lo, v_hi, tight=tight)
        f_lo, f_hi = f_bounds(p, v_lo, v_hi, u_lo, u_hi)
        fd = list(p.f_dims)
        return (dot_upper(g_lo, g_hi, f_lo[:, fd], f_hi[:, fd]),)

    if lo.shape[0] == 0:
        return np.empty(0)
    return map_fixed_batches(rows, [lo, hi, fixed])[0]


def sample_points(lo: F64, hi: F64) -> F64:
    """The probe points of each leaf and 16 interior points of a fixed pattern (the same for
    every leaf): shape (N, 17 + 2^d, d)."""
    d = lo.shape[1]
    frac = np.random.default_rng(20261212).random((16, d))
    interior = lo[:, None, :] + frac[None, :, :] * (hi - lo)[:, None, :]
    return np.concatenate([probe_points(lo, hi), interior], axis=1)


def float_sign_change(p: Problem, lo: F64, hi: F64) -> np.ndarray:
    """Whether plain float evaluation of B at the sample points changes sign in each leaf (a
    ranking heuristic, never a proof)."""
    n, d = lo.shape
    pts = sample_points(lo, hi)
    vals = p.barrier.points(pts.reshape(-1, d)).reshape(n, -1)
    return np.asarray((vals.min(axis=1) < 0) & (vals.max(axis=1) > 0))


ASCENT_STEPS = 24


def _toward_sign(p: Problem, x: F64, lo: F64, hi: F64, sign: F64) -> tuple[F64, np.ndarray]:
    """Projected gradient steps on ``sign·B`` inside the leaf from ``x`` (with backtracking
    from the leaf's size down), until ``sign·B > 0``: the point reached, and whether it has
    the wanted sign. Moving along ∇B and sliding along the leaf's faces finds a zero that
    the sample points straddle only between them."""
    width = (hi - lo).max(axis=1, keepdims=True)
    val = sign * p.barrier.points(x)
    for _ in range(ASCENT_STEPS):
        todo = val <= 0
        if not todo.any():
            break
        g = sign[:, None] * p.barrier.gradient_points(x)
        g = np.where(((x <= lo) & (g < 0)) | ((x >= hi) & (g > 0)), 0.0, g)  # along faces
        nrm = np.sqrt((g * g).sum(axis=1, keepdims=True))
        u = np.where(nrm > 0, g / np.where(nrm > 0, nrm, 1.0), 0.0)
        best_x, best_v = x.copy(), val.copy()
        for t in (1.0, 0.25, 1 / 16, 1 / 256, 1 / 4096, 2.0**-20):
            trial = np.clip(x + t * width * u, lo, hi)
            v = sign * p.barrier.points(trial)
            better = todo & (v > best_v)
            best_x[better], best_v[better] = trial[better], v[better]
        x, val = best_x, best_v
    return x, np.asarray(val > 0)


def _locate_roots(p: Problem, lo: F64, hi: F64) -> tuple[F64, np.ndarray]:
    """A float root of B per leaf: bisection between a negative and a positive sample point,
    or, where the samples do not change sign, between the best sample and a point of the
    other sign reached from it along ∇B (:func:`_toward_sign`)."""
    n, d = lo.shape
    pts = sample_points(lo, hi)
    vals = p.barrier.points(pts.reshape(-1, d)).reshape(n, -1)
    rows = np.arange(n)
    neg = np.argmin(vals, axis=1)
    pos = np.argmax(vals, axis=1)
    ok = (vals[rows, neg] < 0) & (vals[rows, pos] > 0)
    a = pts[rows, neg]
    b = pts[rows, pos]
    miss = np.nonzero(~ok)[0]
    if miss.size:  # every sample has one sign: walk from the best one towards the other sign
        want = np.where(vals[miss, pos[miss]] > 0, -1.0, 1.0)  # samples all ≥ 0: go below
        start = np.where((want > 0)[:, None], pts[miss, pos[miss]], pts[miss, neg[miss]])
        x, found = _toward_sign(p, start, lo[miss], hi[miss], want)
        up, down = miss[found & (want > 0)], miss[found & (want < 0)]
        b[up] = x[found & (want > 0)]
        a[down] = x[found & (want < 0)]
        ok[miss[found]] = True
    for _ in range(BISECTION_STEPS):
        mid = 0.5 * a + 0.5 * b
        below = p.barrier.points(mid) < 0
        a = np.where(below[:, None], mid, a)
        b = np.where(below[:, None], b, mid)
    return 0.5 * a + 0.5 * b, ok


MAX_VERTICES = 32
"""Up to this many vertices of the non-domain variables' box are tried as fixed values."""


def _candidate_fixed(p: Problem, n: int) -> list[F64]:
    """Admissible values of the non-domain variables to try: the midpoint, each variable at
    each end of its interval with the others at the midpoint, and every vertex of their box
    when there are at most MAX_VERTICES (the worst disturbance often is a vertex)."""
    mid = 0.5 * p.var_lo + 0.5 * p.var_hi
    cands = [mid]
    dims = set(p.dim_columns)
    free = [c for c in range(p.var_lo.size) if c not in dims and p.var_lo[c] != p.var_hi[c]]
    for c in free:
        for end in (p.var_lo[c], p.var_hi[c]):
            v = mid.copy()
            v[c] = end
            cands.append(v)
    if 2 < (1 << len(free)) <= MAX_VERTICES:
        for bits in range(1 << len(free)):
            v = mid.copy()
            for i, c in enumerate(free):
                v[c] = p.var_hi[c] if (bits >> i) & 1 else p.var_lo[c]
            cands.append(v)
    return [np.broadcast_to(v, (n, v.size)).copy() for v in cands]


def _project_to_zero(p: Problem, x: F64, lo: F64, hi: F64) -> F64:
    for _ in range(3):
        b = p.barrier.points(x)
        g = p.barrier.gradient_points(x)
        nrm = (g * g).sum(axis=1)
        step = np.where(nrm > 0, b / np.where(nrm > 0, nrm, 1.0), 0.0)
        x = np.clip(x - step[:, None] * g, lo, hi)
    return x


def _descend(p: Problem, x: F64, fixed: F64, lo: F64, hi: F64) -> F64:
    """A few projected-gradient steps lowering L_f B along {B = 0} inside the leaf."""
    width = hi - lo
    h = width * 1e-6
    for _ in range(DESCENT_STEPS):
        phi = lie_points(p, x, fixed)
        grad = np.empty_like(x)
        for i in range(x.shape[1]):
            xi = x.copy()
            xi[:, i] += h[:, i]
            grad[:, i] = (lie_points(p, xi, fixed) - phi) / h[:, i]
        g = p.barrier.gradient_points(x)
        nrm = (g * g).sum(axis=1, keepdims=True)
        tangent = grad - (grad * g).sum(axis=1, keepdims=True) * g / np.where(nrm > 0, nrm, 1.0)
        scale = np.abs(tangent / np.where(width > 0, width, 1.0)).max(axis=1, keepdims=True)
        step = 0.1 * tangent / np.where(scale > 0, scale, 1.0)
        trial = _project_to_zero(p, np.clip(x - step, lo, hi), lo, hi)
        better = lie_points(p, trial, fixed) < phi
        x = np.where(better[:, None], trial, x)
    return x


def search(p: Problem, lo: F64, hi: F64, *, depth: int, tight: bool = True) -> Witnesses:
    """Search every leaf (rows of lo/hi) for a proven violation: boxes around the point found,
    of half-widths (leaf width)/2^k for k = 2 … depth + 1, all tried at once; the largest
    proved one is kept."""
    n = lo.shape[0]
    x, has_root = _locate_roots(p, lo, hi)
    cands = _candidate_fixed(p, n)
    phis = np.stack([lie_points(p, x, c) for c in cands], axis=1)
    choice = np.argmin(np.where(np.isnan(phis), np.inf, phis), axis=1)
    fixed = np.stack(cands, axis=1)[np.arange(n), choice]
    x = _descend(p, x, fixed, lo, hi)

    proved = np.zeros(n, dtype=bool)
    box_lo, box_hi = lo.copy(), hi.copy()
    p_minus, p_plus = x.copy(), x.copy()
    lie_up = np.full(n, np.inf)
    width = hi - lo
    g = p.barrier.gradient_points(x)
    direction = np.where(g >= 0, 1.0, -1.0)
    # every shrinking level at once: box k has half-width (leaf width) / 2^k
    idx = np.nonzero(has_root)[0]
    levels = np.arange(2, depth + 2)
    if idx.size:
        rows = np.repeat(idx, levels.size)
        rho = width[rows] * (0.5 ** np.tile(levels, idx.size))[:, None]
        b_lo = np.maximum(x[rows] - rho, lo[rows])
        b_hi = np.minimum(x[rows] + rho, hi[rows])
        pm = np.clip(x[rows] - 0.9 * rho * direction[rows], b_lo, b_hi)
        pp = np.clip(x[rows] + 0.9 * rho * direction[rows], b_lo, b_hi)
        _, vm_hi = point_value_bounds(p, pm)
        vp_lo, _ = point_value_bounds(p, pp)
        up_ = lie_upper_fixed(p, b_lo, b_hi, fixed[rows], tight=tight)
        ok = ((vm_hi < 0) & (vp_lo > 0) & (up_ < 0)).reshape(idx.size, levels.size)
        # the largest proved box of each leaf
        has = ok.any(axis=1)
        first = np.argmax(ok, axis=1)
        sel = np.arange(idx.size) * levels.size + first
        hit = idx[has]
        sel = sel[has]
        proved[hit] = True
        box_lo[hit], box_hi[hit] = b_lo[sel], b_hi[sel]
        p_minus[hit], p_plus[hit] = pm[sel], pp[sel]
        lie_up[hit] = up_[sel]
    fixed_full = fixed.copy()
    fixed_full[:, list(p.dim_columns)] = x
    return Witnesses(proved, box_lo, box_hi, p_minus, p_plus, fixed_full, lie_up)


def verify_witness(
    p: Problem,
    box_lo: F64,
    box_hi: F64,
    p_minus: F64,
    p_plus: F64,
    fixed: F64,
) -> np.ndarray:
    """Re-prove recorded witnesses (for ``verify --recheck``): same three interval facts."""
    inside = (box_lo <= p_minus).all(1) & (p_minus <= box_hi).all(1)
    inside &= (box_lo <= p_plus).all(1) & (p_plus <= box_hi).all(1)
    within = np.ones(box_lo.shape[0], dtype=bool)
    dims = list(p.dim_columns)
    for c in range(p.var_lo.size):
        if c in dims:
            continue
        within &= (fixed[:, c] >= p.var_lo[c]) & (fixed[:, c] <= p.var_hi[c])
    _, vm_hi = point_value_bounds(p, p_minus)
    vp_lo, _ = point_value_bounds(p, p_plus)
    up_ = lie_upper_fixed(p, box_lo, box_hi, fixed)
    return inside & within & (vm_hi < 0) & (vp_lo > 0) & (up_ < 0)
