"""The per-cell algorithm on one chunk of base cells (interval mode).

1. Bound B over each cell: ``B_U < 0`` outside, ``B_L > 0`` inside, else a boundary candidate,
   with a *proven zero* when interval evaluation at two probe points (centre and corners) gives
   opposite signs.
2. Candidates: bound L_f B over the cell (:mod:`abfcert.check.bounds`); ``> τ`` certifies.
3. Otherwise bisect (all dimensions at once, up to ``depth`` levels); children whose B bounds
   exclude 0 drop out; a cell is certified when all its remaining leaves are.
4. Leaves still undecided get the counterexample search (:mod:`abfcert.check.witness`); a cell
   with a proven violation is marked so, otherwise it is undecided.
5. Enclosure: every cell touching ∂D must have ``B_U < 0`` (refined by bisection if needed).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from abfcert.check.bisect import prove_by_bisection
from abfcert.check.bounds import LeafBounds, leaf_bounds, point_value_bounds, value_bounds
from abfcert.check.grid import Grid, split, split_mask
from abfcert.check.problem import Problem
from abfcert.check.settings import Settings
from abfcert.check.witness import Witnesses, search
from abfcert.interval.rounding import F64

OUTSIDE, INSIDE, CERTIFIED, UNDECIDED, VIOLATION = 0, 1, 2, 3, 4
STATUS_NAMES = ("outside", "inside", "certified", "undecided", "violation")


@dataclass
class ChunkResult:
    """Results for the base cells ``index``; boundary arrays are aligned with ``b_index``."""

    index: np.ndarray
    status: np.ndarray  # uint8 per cell
    b_index: np.ndarray  # flat indices of boundary candidates (status >= CERTIFIED)
    zero: np.ndarray  # proven zero
    zero_pair: np.ndarray  # probe pair (neg, pos) encoded neg * 64 + pos, or -1
    b_lo: F64
    b_hi: F64
    lie_lo: F64  # worst (smallest) Lie lower bound over the cell's final leaves
    orient: np.ndarray  # int8 orientation class
    area_total: F64
    area_leak: F64
    leaves: np.ndarray  # leaves examined per cell
    leak_lo: F64  # hull of the uncertified leaves (NaN when certified)
    leak_hi: F64
    enclosure_failed: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    enclosure_worst: F64 = field(default_factory=lambda: np.empty(0))
    witness_cells: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    witnesses: Witnesses | None = None
    searched: int = 0


def _probe_points(lo: F64, hi: F64) -> F64:
    d = lo.shape[1]
    k = 1 << d
    bits = (np.arange(k)[:, None] >> np.arange(d)[None, :]) & 1
    corners = np.where(bits[None] == 1, hi[:, None, :], lo[:, None, :])
    centre = (0.5 * lo + 0.5 * hi)[:, None, :]
    return np.concatenate([centre, corners], axis=1)


def proven_zeros(p: Problem, lo: F64, hi: F64) -> tuple[np.ndarray, np.ndarray]:
    """Whether interval evaluation at two probe points proves opposite signs of B."""
    n, d = lo.shape
    if n == 0:
        return np.zeros(0, dtype=bool), np.zeros(0, dtype=np.int16)
    pts = _probe_points(lo, hi).reshape(-1, d)
    k = 1 + (1 << d)
    # neighbouring cells share corners: bound every distinct point once (rows compared as bytes)
    keys = np.ascontiguousarray(pts).view(np.dtype((np.void, pts.dtype.itemsize * d))).ravel()
    _, first, inv = np.unique(keys, return_index=True, return_inverse=True)
    uniq = pts[first]
    u_lo, u_hi = point_value_bounds(p, uniq)
    inv = inv.reshape(-1)
    v_lo, v_hi = u_lo[inv].reshape(n, k), u_hi[inv].reshape(n, k)
    neg = np.argmin(v_hi, axis=1)
    pos = np.argmax(v_lo, axis=1)
    rows = np.arange(n)
    ok = (v_hi[rows, neg] < 0) & (v_lo[rows, pos] > 0)
    pair = np.where(ok, neg * 64 + pos, -1).astype(np.int16)
    return ok, pair


def probe_point(lo: F64, hi: F64, which: int) -> F64:
    """The probe point number ``which`` (0 = centre, 1.. = corners) of each box."""
    return _probe_points(lo, hi)[:, which, :]


def _orientation(g_lo: F64, g_hi: F64, widths: F64) -> np.ndarray:
    mid = 0.5 * g_lo + 0.5 * g_hi
    mid = np.where(np.isfinite(mid), mid, 0.0)
    return np.argmax(np.abs(mid) * widths, axis=1).astype(np.int8)  # type: ignore[no-any-return]


def _area(g_lo: F64, g_hi: F64, lo: F64, hi: F64, dom_w: F64) -> F64:
    """Expected area of a level set crossing each box, in domain-normalised coordinates:
    ``V / Σ|n_i| h_i`` for unit normal n (Cavalieri over the crossing offsets)."""
    g = 0.5 * g_lo + 0.5 * g_hi
    g = np.where(np.isfinite(g), g, 0.0)
    h = (hi - lo) / dom_w
    gn = g * dom_w
    vol = np.prod(h, axis=1)
    norm = np.sqrt((gn * gn).sum(axis=1))
    denom = (np.abs(gn) * h).sum(axis=1)
    fallback = vol / np.max(h, axis=1)
    return np.where(denom > 0, vol * norm / np.where(denom > 0, denom, 1.0), fallback)  # type: ignore[no-any-return]


BLOCK_LEVELS = (4, 2)
"""Cells per block edge of the coarse levels of the classification (see :func:`classify`).
Measured on a paper-size candidate: blocks of 16 or 8 cells stay undecided ~75 % of the time
(useless), blocks of 4 and 2 decide ~55 % and ~85 %; the two levels cut the number of cells
bounded individually to ~20 %."""


def classify(p: Problem, grid: Grid, s: Settings, index: np.ndarray) -> tuple[np.ndarray, F64, F64]:
    """Status OUTSIDE / INSIDE / CERTIFIED(= boundary candidate) per cell, and B bounds.

    Coarse to fine: blocks of 4, then 2 cells per edge, aligned to the global grid, are
    bounded first; every cell of a block whose B bounds exclude 0 takes the block's sign (B
    has that sign on the whole block, so on the cell). Only cells in undecided blocks are
    bounded themselves. A cell's status depends on the cell and its fixed global blocks only,
    never on the chunk. B bounds are returned for the cells bounded individually (NaN for the
    others, which are never boundary candidates)."""
    n = index.size
    status = np.full(n, 255, dtype=np.uint8)
    b_lo = np.full(n, np.nan)
    b_hi = np.full(n, np.nan)
    multi = np.stack(grid.multi_index(index), axis=1)
    shape = np.array(grid.shape)
    todo = np.arange(n)
    for f in BLOCK_LEVELS:
        if todo.size == 0:
            break
        size = np.minimum(f, shape)
        if (size <= 1).all():
            continue
        start = (multi[todo] // size) * size
        flat_start = np.ravel_multi_index(tuple(start.T), grid.shape)
        uniq, inv = np.unique(flat_start, return_inverse=True)
        keys = np.stack(np.unravel_index(uniq, grid.shape), axis=1)
        inv = inv.reshape(-1)
        stop = np.minimum(keys + size, shape)
        k_lo = np.stack([grid.edges[i][keys[:, i]] for i in range(grid.n_dims)], axis=1)
        k_hi = np.stack([grid.edges[i][stop[:, i]] for i in range(grid.n_dims)], axis=1)
        v_lo, v_hi = value_bounds(p, k_lo, k_hi, tight=s.tight)
        out = v_hi[inv] < 0
        ins = v_lo[inv] > 0
        status[todo[out]] = OUTSIDE
        status[todo[ins]] = INSIDE
        todo = todo[~(out | ins)]
    if todo.size:
        lo, hi = grid.boxes(index[todo])
        c_lo, c_hi = value_bounds(p, lo, hi, tight=s.tight)
        status[todo] = np.where(c_hi < 0, OUTSIDE, np.where(c_lo > 0, INSIDE, CERTIFIED))
        b_lo[todo], b_hi[todo] = c_lo, c_hi
    return status, b_lo, b_hi


def certifies(p: Problem, lb: LeafBounds, tau: float) -> np.ndarray:
    """The claimed condition on each leaf: ``L_f B > τ`` (boundary form) or
    ``L_f B + γ B > τ`` (γ form), both from lower bounds (``L_f B + γB ≥ lie_lo + γ b_lo``)."""
    if p.gamma is None:
        return lb.lie_lo > tau
    with np.errstate(invalid="ignore"):
        total = lb.lie_lo + p.gamma * lb.b_lo
    return np.where(np.isnan(total), False, total > tau)


def interior_failures(
    p: Problem, grid: Grid, s: Settings, cells: np.ndarray
) -> tuple[int, np.ndarray]:
    """γ form only: cells proved inside where ``L_f B + γB > τ`` could not be proved (after
    refinement). Returns their number and the first few indices."""
    if p.gamma is None or cells.size == 0:
        return 0, np.empty(0, dtype=np.int64)
    lo, hi = grid.boxes(cells)

    def holds(a: F64, b: F64) -> tuple[np.ndarray, None]:
        return certifies(p, leaf_bounds(p, a, b, tight=s.tight), s.tau), None

    failed = prove_by_bisection(lo, hi, holds, depth=s.depth).failed
    return int(failed.size), cells[failed[:100]]


def check_chunk(p: Problem, grid: Grid, s: Settings, index: np.ndarray) -> ChunkResult:
    status, b_lo, b_hi = classify(p, grid, s, index)
    cand = np.nonzero(status == CERTIFIED)[0]
    lo, hi = grid.boxes(index[cand])
    cand_rows = cand
    cand = np.arange(cand.size)
    c_lo, c_hi = lo, hi
    n_c = cand.size
    zero, pair = proven_zeros(p, c_lo, c_hi)
    dom_w = p.domain_hi - p.domain_lo
    widths = grid.widths()

    lb = leaf_bounds(p, c_lo, c_hi, tight=s.tight)
    orient = _orientation(lb.g_lo, lb.g_hi, widths) if n_c else np.zeros(0, dtype=np.int8)
    area_total = np.zeros(n_c)
    area_leak = np.zeros(n_c)
    lie_worst = lb.lie_lo.copy()
    leaves = np.ones(n_c, dtype=np.int64)
    ok0 = certifies(p, lb, s.tau)
    area_total[ok0] = _area(lb.g_lo[ok0], lb.g_hi[ok0], c_lo[ok0], c_hi[ok0], dom_w)

    # refinement
    pend = np.nonzero(~ok0)[0]
    pend_lo, pend_hi = c_lo[pend], c_hi[pend]
    pend_lie = lb.lie_lo[pend]
    pend_g_lo, pend_g_hi = lb.g_lo[pend], lb.g_hi[pend]
    depth = 0 if s.near_boundary_only else s.depth
    for _ in range(depth):
        if pend.size == 0:
            break
        ch_lo, ch_hi, _ = split(pend_lo, pend_hi)
        k = ch_lo.shape[0] // pend.size
        parent = np.repeat(pend, k)
        real = split_mask(ch_lo, ch_hi)
        # over budget: keep the parent's leaves as they are instead of splitting them
        counts = np.bincount(pend, minlength=n_c)
        over = (counts * k + leaves > s.max_leaves_per_cell)[pend]
        keep_whole = np.nonzero(over)[0]
        real &= ~np.repeat(over, k)
        lie_worst[np.unique(pend[~over])] = np.inf  # refined cells: worst over the new leaves
        ch_lo, ch_hi, parent = ch_lo[real], ch_hi[real], parent[real]
        vb_lo, vb_hi = value_bounds(p, ch_lo, ch_hi, tight=s.tight)
        crossing = ~((vb_hi < 0) | (vb_lo > 0))  # NaN bounds prove nothing: kept
        ch_lo, ch_hi, parent = ch_lo[crossing], ch_hi[crossing], parent[crossing]
        leaves += np.bincount(parent, minlength=n_c)
        clb = leaf_bounds(p, ch_lo, ch_hi, tight=s.tight)
        good = certifies(p, clb, s.tau)
        np.add.at(
            area_total,
            parent[good],
            _area(clb.g_lo[good], clb.g_hi[good], ch_lo[good], ch_hi[good], dom_w),
        )
        bad = ~good
        new_pend = np.concatenate([parent[bad], pend[keep_whole]])
        new_lo = np.concatenate([ch_lo[bad], pend_lo[keep_whole]])
        new_hi = np.concatenate([ch_hi[bad], pend_hi[keep_whole]])
        new_lie = np.concatenate([clb.lie_lo[bad], pend_lie[keep_whole]])
        new_glo = np.concatenate([clb.g_lo[bad], pend_g_lo[keep_whole]])
        new_ghi = np.concatenate([clb.g_hi[bad], pend_g_hi[keep_whole]])
        np.minimum.at(lie_worst, parent, clb.lie_lo)
        pend, pend_lo, pend_hi, pend_lie, pend_g_lo, pend_g_hi = (
            new_pend,
            new_lo,
            new_hi,
            new_lie,
            new_glo,
            new_ghi,
        )
        if keep_whole.size:
            break

    a_pend = _area(pend_g_lo, pend_g_hi, pend_lo, pend_hi, dom_w) if pend.size else np.zeros(0)
    np.add.at(area_total, pend, a_pend)
    np.add.at(area_leak, pend, a_pend)
    unc = np.zeros(n_c, dtype=bool)
    unc[pend] = True
    d = lo.shape[1]
    leak_lo = np.full((n_c, d), np.nan)
    leak_hi = np.full((n_c, d), np.nan)
    if pend.size:
        leak_lo[unc] = np.inf
        leak_hi[unc] = -np.inf
        np.minimum.at(leak_lo, pend, pend_lo)
        np.maximum.at(leak_hi, pend, pend_hi)

    c_status = np.full(n_c, CERTIFIED, dtype=np.uint8)
    c_status[unc] = UNDECIDED
    result_w: Witnesses | None = None
    w_cells = np.empty(0, dtype=np.int64)
    searched = 0
    if (
        pend.size
        and p.candidate.loop.kind == "continuous"
        and s.search
        and not s.near_boundary_only
    ):
        # one search per uncertified cell: its leaf with the smallest Lie lower bound
        order = np.lexsort((pend_lie, pend))
        first = order[np.r_[True, pend[order][1:] != pend[order][:-1]]]
        w = search(p, pend_lo[first], pend_hi[first], depth=s.witness_depth, tight=s.tight)
        searched = first.size
        hit = w.proved
        c_status[pend[first][hit]] = VIOLATION
        w_cells = index[cand_rows[pend[first][hit]]]
        result_w = Witnesses(
            w.proved[hit],
            w.box_lo[hit],
            w.box_hi[hit],
            w.p_minus[hit],
            w.p_plus[hit],
            w.fixed[hit],
            w.lie_upper[hit],
        )
    status[cand_rows] = c_status

    enc_failed, enc_worst = _enclosure(p, grid, s, index, status)
    return ChunkResult(
        index=index,
        status=status,
        b_index=index[cand_rows],
        zero=zero,
        zero_pair=pair,
        b_lo=b_lo[cand_rows],
        b_hi=b_hi[cand_rows],
        # a cell whose leaves all dropped out has no Lie bound to report
        lie_lo=np.where(lie_worst == np.inf, np.nan, lie_worst),
        orient=orient,
        area_total=area_total,
        area_leak=area_leak,
        leaves=leaves,
        leak_lo=leak_lo,
        leak_hi=leak_hi,
        enclosure_failed=enc_failed,
        enclosure_worst=enc_worst,
        witness_cells=w_cells,
        witnesses=result_w,
        searched=searched,
    )


def _enclosure(
    p: Problem, grid: Grid, s: Settings, index: np.ndarray, status: np.ndarray
) -> tuple[np.ndarray, F64]:
    """Cells touching ∂D without a proof of ``B_U < 0`` (after refinement), and their worst
    upper bound."""
    rows = np.nonzero(grid.touches_boundary(index) & (status != OUTSIDE))[0]
    lo, hi = grid.boxes(index[rows])

    def negative(a: F64, b: F64) -> tuple[np.ndarray, F64]:
        _, b_hi = value_bounds(p, a, b, tight=s.tight)
        return b_hi < 0, b_hi

    proof = prove_by_bisection(lo, hi, negative, depth=s.depth, worst="max")
    assert proof.worst is not None
    return index[rows[proof.failed]], proof.worst[proof.failed]
