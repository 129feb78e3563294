"""The rounds' side-condition check: enclosure (B < 0 on every cell touching ∂D) and
separation (B < 0 on the unsafe boxes, B ≥ 0 on the initial box) proved on a round's
candidate exactly as the full check proves them (its own functions, with the leaf budget of
the shipped check command: ``--side-leaves-per-cell 65536``, certificates/dynamic-5d/README.md),
and the cells it leaves unproved searched in float for the
next round's anchors.

A float probe of ∂D or of a box's surface misses what the check sees: a cell touching ∂D must
have B < 0 on the whole cell, one cell deep, and the check's bounds fail on slivers no uniform
probe meets. Here each unproved cell gets ``n`` uniform points, the worst few of which climb
(projected signed-gradient ascent of the wrong-signed B, within the cell) to the cell's worst
float point. The points where ``sign·B`` is below the anchor margin join the anchors, worst
first.

Cells where float B already has the wrong sign at a point (by more than ``FLOAT_SLACK``, far
above a float evaluation's error) are certainly unproved: the check's bound there is at least
B at that point. They are counted and searched without the bisection, which on an early
round's thousands of such cells took about 480 s of a 740 s round (measured).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

ASCENT_STARTS = 8  # starts per cell that climb
ASCENT_STEPS = 24
ASCENT_STEP = 0.05  # of the cell's width, per step
SIDE_LEAVES = 65_536  # the side proofs' leaf budget per cell, as the shipped check sets it
SCREEN_POINTS = 32  # float points per cell of the screen (its centre and uniform ones)
FLOAT_SLACK = 1e-9


@dataclass(frozen=True)
class SideWitnesses:
    """What the side check found on one round's candidate."""

    enclosure_unproved: int  # cells touching ∂D without a proof of B < 0 (wrong ones included)
    enclosure_wrong: int  # of them, cells where B ≥ 0 at a point (in float, or proved)
    separation_unproved: int  # cells of the unsafe and initial boxes not proved
    separation_wrong: int
    faces: np.ndarray  # float points for the face anchors (B < −m_f wanted), worst first
    unsafe: np.ndarray  # for the unsafe-box anchors (B < −m_o)
    initial: np.ndarray  # for the initial anchors (B ≥ m_i)
    seconds: float

    @property
    def unproved(self) -> int:
        return self.enclosure_unproved + self.separation_unproved


def _climb(net: Any, lo: np.ndarray, hi: np.ndarray, sign: float, n: int) -> np.ndarray:
    """Per cell (rows of lo/hi): ``ASCENT_STARTS`` points that minimise ``sign·B`` in float,
    from the best of ``n`` uniform points plus the cell's centre; shape (cells·starts, d)."""
    import torch

    rng = np.random.default_rng(0)  # the cells, not the stream, make the points differ
    c, d = lo.shape
    u = rng.random((c, n, d))
    x = lo[:, None, :] + u * (hi - lo)[:, None, :]
    x[:, 0] = 0.5 * (lo + hi)
    with torch.no_grad():
        v = sign * net(torch.tensor(x.reshape(-1, d), dtype=torch.float32)).numpy()
    k = min(ASCENT_STARTS, n)
    top = np.argsort(v.reshape(c, n), axis=1, kind="stable")[:, :k]
    x = np.take_along_axis(x, top[:, :, None], axis=1)
    lo_t = torch.tensor(np.repeat(lo, k, axis=0))
    hi_t = torch.tensor(np.repeat(hi, k, axis=0))
    step = ASCENT_STEP * (hi_t - lo_t)
    z = torch.tensor(x.reshape(-1, d))
    for _ in range(ASCENT_STEPS):
        z.requires_grad_(True)
        g = torch.autograd.grad((sign * net(z.float())).sum(), z)[0]
        with torch.no_grad():
            z = torch.minimum(torch.maximum(z - step * torch.sign(g), lo_t), hi_t)
    return z.detach().numpy()  # type: ignore[no-any-return]


def float_wrong(p: Any, lo: np.ndarray, hi: np.ndarray, sign: float) -> np.ndarray:
    """Per box: float ``sign·B < −FLOAT_SLACK`` at its centre or one of ``SCREEN_POINTS − 1``
    uniform points (seeded by nothing but the boxes' order)."""
    rng = np.random.default_rng(1)
    out = np.zeros(lo.shape[0], dtype=bool)
    for a in range(0, lo.shape[0], 4096):
        l, h = lo[a : a + 4096], hi[a : a + 4096]
        u = rng.random((l.shape[0], SCREEN_POINTS, l.shape[1]))
        u[:, 0] = 0.5
        x = l[:, None, :] + u * (h - l)[:, None, :]
        v = sign * p.barrier.points(x.reshape(-1, l.shape[1])).reshape(l.shape[0], -1)
        out[a : a + 4096] = (v < -FLOAT_SLACK).any(axis=1)
    return out


def _within(p: Any, grid: Any, box: Any, cells: np.ndarray) -> tuple[np.ndarray, ...]:
    """The cells of ``cells`` that meet ``box``, and their intersections with it (lo, hi)."""
    from abfcert.check.separation import full_box

    blo, bhi = full_box(p, box)
    meet = np.intersect1d(grid.cells_meeting(blo, bhi), cells)
    lo, hi = grid.boxes(meet)
    return meet, np.maximum(lo, blo), np.minimum(hi, bhi)


def worst_points(
    net: Any, x: np.ndarray, sign: float, margin: float, cap: int
) -> tuple[np.ndarray, int]:
    """The rows of ``x`` where float ``sign·B < margin``, worst first (at most ``cap``), and
    how many have the wrong sign (B < 0 where it must be ≥ 0; B ≥ 0 where it must be < 0)."""
    import torch

    if not x.shape[0]:
        return x, 0
    with torch.no_grad():
        v = sign * net(torch.tensor(x, dtype=torch.float32)).numpy().astype(np.float64)
    order = np.argsort(v, kind="stable")
    wrong = int((v < 0).sum()) if sign > 0 else int((v <= 0).sum())
    return x[order[v[order] < margin][:cap]], wrong


def side_witnesses(
    data: bytes,
    net: Any,
    *,
    points: int,
    margins: tuple[float, float, float],
    cap: int,
) -> SideWitnesses:
    """Prove the side conditions of candidate ``data`` (its barrier is ``net``) as the check
    does; ``points`` uniform float points per unproved cell; ``margins`` = (m_f, m_o, m_i)."""
    from abfcert.check.classify import classify
    from abfcert.check.enclosure import enclosure_failures
    from abfcert.check.grid import Grid
    from abfcert.check.problem import compile_candidate
    from abfcert.check.separation import check_box
    from abfcert.check.settings import Settings
    from abfcert.check.status import INSIDE, OUTSIDE
    from abfcert.schema import load_candidate

    t = time.perf_counter()
    cand = load_candidate(data)
    p = compile_candidate(cand)
    grid = Grid.build(cand.domain.lo, cand.domain.hi, cand.grid.cells)
    s = Settings(workers=1, side_leaves_per_cell=SIDE_LEAVES)
    m_f, m_o, m_i = margins
    every = np.arange(grid.n_cells, dtype=np.int64)
    status, _, _ = classify(p, grid, s, every)
    touching = every[grid.touches_boundary(every) & (status != OUTSIDE)]
    known = float_wrong(p, *grid.boxes(touching), -1.0)
    bad, upper, wrong_f = [touching[known]], [np.full(int(known.sum()), np.inf)], int(known.sum())
    rest = touching[~known]
    for k in range(0, rest.size, 20_000):
        chunk = rest[k : k + 20_000]
        f, w, r, _ = enclosure_failures(p, grid, s, chunk, status[chunk])
        bad.append(f)
        upper.append(w)
        wrong_f += int(r.size)
    cells = np.concatenate(bad)
    worst_first = cells[np.argsort(-np.concatenate(upper), kind="stable")][:cap]
    faces = _climb(net, *grid.boxes(worst_first), -1.0, points)
    found: dict[bool, list[np.ndarray]] = {True: [], False: []}
    sep_bad = sep_wrong = 0
    for unsafe, group in ((True, cand.unsafe), (False, cand.initial)):
        sign, settled = (-1.0, OUTSIDE) if unsafe else (1.0, INSIDE)
        for i, box in enumerate(group):
            meet, lo, hi = _within(p, grid, box, every[status != settled])
            wrong = float_wrong(p, lo, hi, sign)
            # the check leaves a settled cell alone: marking the float-wrong ones settled
            # keeps them out of its bisection; they are counted here
            st = status.copy()
            st[meet[wrong]] = settled
            r = check_box(p, grid, s, box, i, unsafe=unsafe, status=st)
            sep_bad += r.failed_cells + int(wrong.sum())
            sep_wrong += r.proven + int(wrong.sum())
            _, f_lo, f_hi = _within(p, grid, box, np.asarray(r.failing, dtype=np.int64))
            lo = np.concatenate([lo[wrong][:cap], f_lo])
            hi = np.concatenate([hi[wrong][:cap], f_hi])
            if lo.shape[0]:
                found[unsafe].append(_climb(net, lo, hi, sign, points))
    d = p.n_dims
    cat = {u: np.concatenate(v) if v else np.empty((0, d)) for u, v in found.items()}
    return SideWitnesses(
        enclosure_unproved=int(cells.size),
        enclosure_wrong=wrong_f,
        separation_unproved=sep_bad,
        separation_wrong=sep_wrong,
        faces=worst_points(net, faces, -1.0, m_f, cap)[0],
        unsafe=worst_points(net, cat[True], -1.0, m_o, cap)[0],
        initial=worst_points(net, cat[False], 1.0, m_i, cap)[0],
        seconds=round(time.perf_counter() - t, 2),
    )
