"""Backward propagation over the grid: the first period in which danger may be reached.

Inputs. ``danger`` marks the *dangerous* cells: those the certificate did not decide inside
``{B > 0}`` or certified (outside cells, undecided and violating boundary cells). Every other
cell c is covered by boxes b (``owner[b] = c``; the boxes of a cell tile it), each with

* ``first[b]``: the tube of b over one period (:mod:`abfcert.monitor.enclosure`) may leave the
  domain, meets a dangerous cell, or no enclosure was proved;
* ``[k_lo[b], k_hi[b]]``: an index box of cells such that every point of b's endpoint
  enclosure lies in one of them (the cells whose interior it meets).

Levels. ``L(c) = 0`` for dangerous cells; otherwise ``L(c) = 1`` if some box of c has
``first``, else ``L(c) = 1 + min { L(c') : c' met by the endpoint of some box of c }``, capped at
``N + 1`` ("not within N"). Computed breadth first: at round k = 1, 2, … a cell not yet
levelled gets k when one of its boxes meets a cell of level ≤ k − 1 (counted with a
summed-area table). (An endpoint lies in its tube, so an endpoint meeting a dangerous cell
comes with a ``first`` flag; round 1 only makes the function exact for any input.)

Soundness (what a level guarantees). Let x(0) lie in a cell c with ``L(c) = ℓ ≥ 1`` and let
``x_j = x(jΔt)`` along any solution of the loop (any disturbance in W, hidden states in H).
By induction x_j lies in a cell c_j with ``L(c_j) ≥ ℓ − j`` for j ≤ ℓ − 1: x_j lies in some
box b of c_j (they tile it); if ``L(c_j) ≥ 2`` then b has no ``first`` flag, so x_{j+1} lies in
b's endpoint enclosure, inside the domain, hence in one of the cells of b's index box, each of
level ≥ ``L(c_j) − 1``. For j ≤ ℓ − 2, ``L(c_j) ≥ 2``, so the whole
path over ``[jΔt, (j+1)Δt]`` lies in b's tube, which stays in the domain and meets no
dangerous (closed) cell. Hence: **over the first ℓ − 1 periods the trajectory never touches a
dangerous cell or leaves the domain** — the monitor's "safe for ℓ − 1 steps".
"""

from __future__ import annotations

import numpy as np

from abfcert.monitor.counting import box_counts, summed_area

LEVEL_DTYPE = np.uint8
MAX_STEPS = 254  # levels 0 … N + 1 fit in a byte


MAX_ENUMERATED = 256  # footprints with more cells are counted per round instead


ENUMERATION_CHUNK = 1 << 20  # boxes enumerated at a time (bounds the temporaries)


def _cover_index(
    boxes: np.ndarray, k_lo: np.ndarray, k_hi: np.ndarray, shape: tuple[int, ...]
) -> tuple[np.ndarray, np.ndarray]:
    """Inverse footprints in CSR form: for every cell c, ``covering[indptr[c]:indptr[c+1]]``
    are the boxes (from ``boxes``) whose footprint contains c."""
    n = int(np.prod(shape))
    cell_t = np.int32 if n < 2**31 else np.int64
    box_t = np.int32 if k_lo.shape[0] < 2**31 else np.int64
    flats, owners = [], []
    for a0 in range(0, boxes.size, ENUMERATION_CHUNK):
        chunk = boxes[a0 : a0 + ENUMERATION_CHUNK]
        lo = k_lo[chunk].astype(np.int64)
        ext = k_hi[chunk].astype(np.int64) - lo + 1
        size = np.prod(ext, axis=1)
        which = np.repeat(np.arange(chunk.size), size)
        t = np.arange(which.size, dtype=np.int64) - np.repeat(np.cumsum(size) - size, size)
        flat = np.zeros(which.size, dtype=np.int64)
        stride = 1
        for a in range(len(shape) - 1, -1, -1):
            e = ext[which, a]
            flat += (lo[which, a] + t % e) * stride
            t //= e
            stride *= shape[a]
        flats.append(flat.astype(cell_t))
        owners.append(chunk[which].astype(box_t))
    flat_all = np.concatenate(flats) if flats else np.empty(0, dtype=cell_t)
    order = np.argsort(flat_all, kind="stable")
    indptr = np.searchsorted(flat_all[order], np.arange(n + 1, dtype=cell_t))
    covering = np.concatenate(owners)[order] if owners else np.empty(0, dtype=box_t)
    return indptr, covering


def _covering(indptr: np.ndarray, covering: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """The boxes whose footprint contains one of ``cells`` (with repeats)."""
    start, stop = indptr[cells], indptr[cells + 1]
    n = stop - start
    if n.sum() == 0:
        return np.empty(0, dtype=covering.dtype)
    base = np.repeat(start - (np.cumsum(n) - n), n)
    return covering[base + np.arange(int(n.sum()))]


def propagate(
    danger: np.ndarray,
    shape: tuple[int, ...],
    owner: np.ndarray,
    first: np.ndarray,
    k_lo: np.ndarray,
    k_hi: np.ndarray,
    steps: int,
) -> np.ndarray:
    """Levels 0 … ``steps`` + 1 per cell (flat, C order); see the module doc.

    Breadth first over the inverse footprints: once the cells of level k − 1 are known, the
    boxes whose footprint contains one of them give their (not yet levelled) cells level k.
    Each (box, cell of its footprint) pair is visited once; the few boxes with footprints of
    more than ``MAX_ENUMERATED`` cells are counted against the level-(≤ k − 1) cells with a
    summed-area table each round instead."""
    if not 1 <= steps <= MAX_STEPS:
        raise ValueError(f"steps must be in 1 … {MAX_STEPS}")
    n = int(np.prod(shape))
    beyond = steps + 1
    covered = np.zeros(n, dtype=bool)
    covered[owner] = True
    if not (covered | danger).all():
        raise ValueError("every cell that is not dangerous needs at least one box")
    level = np.full(n, beyond, dtype=LEVEL_DTYPE)
    level[danger] = 0
    hit_first = np.zeros(n, dtype=bool)
    hit_first[owner[first]] = True
    level[hit_first & ~danger] = 1
    pending = np.flatnonzero(level[owner] == beyond)
    size = np.prod(k_hi[pending].astype(np.int64) - k_lo[pending] + 1, axis=1)
    big = pending[size > MAX_ENUMERATED]
    indptr, covering = _cover_index(pending[size <= MAX_ENUMERATED], k_lo, k_hi, shape)
    frontier = np.flatnonzero(level == 0)
    for k in range(1, beyond):
        hits = owner[_covering(indptr, covering, frontier)]
        if big.size:
            table = summed_area((level <= k - 1).reshape(shape))
            hits = np.concatenate([hits, owner[big[box_counts(table, k_lo[big], k_hi[big]) > 0]]])
            big = big[level[owner[big]] == beyond]
        new = hits[level[hits] == beyond]
        level[new] = k
        frontier = np.flatnonzero(level == k)  # includes the cells levelled 1 by first flags
        if frontier.size == 0:
            break  # the set of levels ≤ k no longer grows: nothing further is reached
    return level


def marking_boxes(
    level: np.ndarray,
    shape: tuple[int, ...],
    owner: np.ndarray,
    first: np.ndarray,
    k_lo: np.ndarray,
    k_hi: np.ndarray,
    steps: int,
) -> np.ndarray:
    """Boxes that give their (not dangerous) cell a level ≤ ``steps``: a ``first`` flag, or an
    endpoint meeting a cell of level ≤ ``steps − 1``. Refining these may raise the level."""
    own = level[owner]
    marked = (own >= 1) & (own <= steps)
    table = summed_area((level <= steps - 1).reshape(shape))
    cand = np.flatnonzero(marked & ~first)
    out = marked & first
    out[cand] = box_counts(table, k_lo[cand], k_hi[cand]) > 0
    return np.asarray(out, dtype=bool)
