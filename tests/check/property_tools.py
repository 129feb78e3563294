"""Independent float-level probes of a check's claims (used by property tests)."""

from __future__ import annotations

import itertools

import numpy as np

from abfcert.check.cells import CERTIFIED
from abfcert.check.grid import Grid
from abfcert.check.run import CheckResult
from abfcert.check.witness import lie_points


def root_points(res: CheckResult, n_segments: int, seed: int) -> np.ndarray:
    """Roots of B found by bisection along random segments through the domain."""
    p = res.problem
    rng = np.random.default_rng(seed)
    a = rng.uniform(p.domain_lo, p.domain_hi, (n_segments, p.n_dims))
    b = rng.uniform(p.domain_lo, p.domain_hi, (n_segments, p.n_dims))
    fa, fb = p.barrier.points(a), p.barrier.points(b)
    keep = np.sign(fa) * np.sign(fb) < 0
    a, b, fa = a[keep], b[keep], fa[keep]
    for _ in range(60):
        m = 0.5 * (a + b)
        fm = p.barrier.points(m)
        same = np.sign(fm) == np.sign(fa)
        a = np.where(same[:, None], m, a)
        fa = np.where(same, fm, fa)
        b = np.where(same[:, None], b, m)
    return 0.5 * (a + b)


def roots_in_certified_cells_are_sound(
    res: CheckResult, *, seed: int, segments: int = 4000
) -> bool:
    """No root of B inside a certified cell has L_f B < 0 for any vertex of the variable box."""
    p = res.problem
    x = root_points(res, segments, seed)
    if x.shape[0] == 0:
        return True
    grid = Grid.build(list(p.domain_lo), list(p.domain_hi), p.candidate.grid.cells)
    idx = []
    for i, e in enumerate(grid.edges):
        k = np.clip(np.searchsorted(e, x[:, i], side="right") - 1, 0, len(e) - 2)
        idx.append(k)
    flat = np.ravel_multi_index(tuple(idx), grid.shape)
    certified = res.cells.status[flat] == CERTIFIED
    x = x[certified]
    if x.shape[0] == 0:
        return True
    others = [c for c in range(len(p.variables)) if c not in p.dim_columns]
    choices = [(p.var_lo[c], p.var_hi[c]) for c in others]
    for combo in itertools.product(*choices) if choices else [()]:
        fixed = np.broadcast_to(0.5 * (p.var_lo + p.var_hi), (x.shape[0], p.var_lo.size)).copy()
        for c, v in zip(others, combo, strict=True):
            fixed[:, c] = v
        lie = lie_points(p, x, fixed)
        # float evaluation error at these magnitudes is far below 1e-9
        if (lie < -1e-9).any():
            return False
    return True


def unsafe_points_negative(res: CheckResult, *, seed: int, n: int = 4000) -> bool:
    p = res.problem
    rng = np.random.default_rng(seed)
    for box in p.candidate.unsafe:
        lo, hi = p.domain_lo.copy(), p.domain_hi.copy()
        for d, a, b in zip(box.dims, box.lo, box.hi, strict=True):
            i = p.dims.index(d)
            lo[i], hi[i] = a, b
        x = rng.uniform(lo, hi, (n, p.n_dims))
        if (p.barrier.points(x) >= 0).any():
            return False
    return True
