"""Building the levels: controller bounds, enclosures, propagation, refinement.

1. The dangerous cells are the certificate's outside, undecided and violating cells; on the
   monitor's grid (:mod:`abfcert.monitor.mesh`) a sub-cell inherits its cell's decision.
2. Every base cell that is not dangerous gets its saturated controller bound over the cell ×
   H × W × S (:mod:`abfcert.monitor.controls`: CROWN for ReLU policies, with its linear
   forms); each of its sub-cells gets its own bound from those (inside the cell's) and its
   one-period enclosure (:mod:`abfcert.monitor.reach`). Chunks run on the process pool. Then
   the levels (:func:`abfcert.monitor.levels.propagate`).
3. Refinement, ``refine_depth`` rounds: the boxes that give a cell its level ≤ N
   (:func:`abfcert.monitor.levels.marking_boxes`; at most ``fine_budget`` children a round,
   the boxes of the lowest-levelled cells first) are split into their 2^d children at float
   midpoints shared by both halves (:func:`abfcert.check.grid.split`: the children tile the
   parent exactly), each child bounded like a sub-cell; the children replace their parent and
   the levels are propagated again. A cell's boxes always tile it, which is all the
   soundness argument of :mod:`abfcert.monitor.levels` needs.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from abfcert.check.grid import Grid, split
from abfcert.check.problem import compile_candidate
from abfcert.check.status import CERTIFIED, INSIDE
from abfcert.interval.rounding import F64
from abfcert.monitor.controls import CellControls, concat_controls
from abfcert.monitor.factors import auto_factors
from abfcert.monitor.levels import marking_boxes, propagate
from abfcert.monitor.mesh import Mesh
from abfcert.monitor.pool import ChunkPool, Result, Task
from abfcert.monitor.settings import MonitorSettings
from abfcert.schema import load_candidate

Progress = Callable[[str, int, int], None]


@dataclass(frozen=True)
class RoundStats:
    """One pass: boxes bounded, cells (of the monitor's grid) at levels 1…N after it, time."""

    name: str
    boxes: int
    marked_cells: int
    seconds: float


@dataclass(frozen=True)
class Reachability:
    """The levels per cell of the monitor's grid (flat, C order) and how they were obtained."""

    levels: np.ndarray
    steps: int
    factors: tuple[int, ...]
    shape: tuple[int, ...]
    boxes: int
    refined_cells: int
    failed_boxes: int
    rounds: list[RoundStats] = field(default_factory=list)


def dangerous_cells(status: np.ndarray) -> np.ndarray:
    """Cells the certificate did not decide inside or certified: outside, undecided, violation."""
    return ~np.isin(status, (INSIDE, CERTIFIED))


_FIELDS = ("owner", "base", "lo", "hi", "first", "k_lo", "k_hi", "failed")


@dataclass
class _Boxes:
    owner: np.ndarray  # the cell of the monitor's grid
    base: np.ndarray  # the row of its base cell in the controls
    lo: F64
    hi: F64
    first: np.ndarray
    k_lo: np.ndarray
    k_hi: np.ndarray
    failed: np.ndarray

    def replace(self, parents: np.ndarray, new: _Boxes) -> _Boxes:
        """These boxes with ``parents`` replaced by ``new`` (their children)."""
        keep = np.ones(self.owner.size, dtype=bool)
        keep[parents] = False
        return _Boxes(*(np.concatenate([getattr(self, n)[keep], getattr(new, n)]) for n in _FIELDS))


def _chunks(n: int, chunk: int) -> list[slice]:
    return [slice(a, min(a + chunk, n)) for a in range(0, n, chunk)]


def _run(
    pool: ChunkPool, tasks: list[Task], n: int, name: str, progress: Progress | None
) -> list[Result]:
    done = 0

    def tick(rows: int) -> None:
        nonlocal done
        done += rows
        if progress is not None:
            progress(name, done, n)

    if progress is not None:
        progress(name, 0, n)
    return list(pool.map(tasks, tick))


def _controls(
    pool: ChunkPool, lo: F64, hi: F64, s: MonitorSettings, progress: Progress | None
) -> CellControls:
    tasks = [Task(lo[c], hi[c]) for c in _chunks(lo.shape[0], s.chunk_size)]
    parts = [r.controls for r in _run(pool, tasks, lo.shape[0], "controller", progress)]
    return concat_controls([c for c in parts if c is not None])


def _reach(
    pool: ChunkPool,
    cells: CellControls,
    owner: np.ndarray,
    base: np.ndarray,
    lo: F64,
    hi: F64,
    s: MonitorSettings,
    name: str,
    progress: Progress | None,
) -> _Boxes:
    chunks = _chunks(owner.size, s.chunk_size)
    tasks = [Task(lo[c], hi[c], cells.take(base[c])) for c in chunks]
    parts = [r.reach for r in _run(pool, tasks, owner.size, name, progress)]
    d = lo.shape[1]

    def cat(name: str, empty: np.ndarray) -> np.ndarray:
        arrs = [getattr(r, name) for r in parts if r is not None]
        return np.concatenate(arrs) if arrs else empty

    return _Boxes(
        owner,
        base,
        lo,
        hi,
        cat("first", np.empty(0, dtype=bool)),
        cat("k_lo", np.empty((0, d), dtype=np.int32)),
        cat("k_hi", np.empty((0, d), dtype=np.int32)),
        cat("failed", np.empty(0, dtype=bool)),
    )


def compute_levels(
    candidate: bytes,
    status: np.ndarray,
    settings: MonitorSettings,
    progress: Progress | None = None,
) -> Reachability:
    """The levels of every cell of the monitor's grid for the candidate's loop and the
    certificate's decisions ``status`` (per base cell, C order)."""
    cand = load_candidate(candidate)
    coarse = Grid.build(cand.domain.lo, cand.domain.hi, cand.grid.cells)
    status = np.asarray(status, dtype=np.uint8).ravel()
    if status.size != coarse.n_cells:
        raise ValueError(f"{status.size} cell decisions for a grid of {coarse.n_cells} cells")
    s = settings
    danger_c = dangerous_cells(status)
    cells = np.flatnonzero(~danger_c)
    if cells.size == 0:  # nothing is certified: every cell is dangerous
        factors0 = s.grid_refine or (1,) * coarse.n_dims
        mesh0 = Mesh.build(coarse, factors0)
        return Reachability(
            np.zeros(mesh0.fine.n_cells, dtype=np.uint8), s.steps, mesh0.factors,
            mesh0.fine.shape, 0, 0, 0, [],
        )  # fmt: skip
    rounds: list[RoundStats] = []
    t0 = time.perf_counter()
    c_lo, c_hi = coarse.boxes(cells)
    with ChunkPool(
        candidate, (1,) * coarse.n_dims, danger_c, dt=s.dt, substeps=s.substeps, workers=s.workers
    ) as pool:
        controls = _controls(pool, c_lo, c_hi, s, progress)
    factors = s.grid_refine
    if factors is None:
        factors = auto_factors(
            compile_candidate(cand),
            c_lo,
            c_hi,
            (controls.u_lo, controls.u_hi),
            s.dt,
            s.substeps,
            s.fine_budget,
        )
    mesh = Mesh.build(coarse, factors)
    rounds.append(RoundStats("controller", cells.size, 0, round(time.perf_counter() - t0, 3)))
    danger = mesh.upsample(danger_c)
    fine, parent = mesh.children(cells)
    f_lo, f_hi = mesh.fine.boxes(fine)
    d = coarse.n_dims
    with ChunkPool(
        candidate, mesh.factors, danger, dt=s.dt, substeps=s.substeps, workers=s.workers
    ) as pool:
        t0 = time.perf_counter()
        boxes = _reach(pool, controls, fine, parent, f_lo, f_hi, s, "enclosures", progress)
        level = _levels(danger, mesh.fine, boxes, s.steps)
        rounds.append(_stats("enclosures", boxes.owner.size, level, s.steps, t0))
        for r in range(1, s.refine_depth + 1):
            t0 = time.perf_counter()
            mark = marking_boxes(
                level, mesh.fine.shape, boxes.owner, boxes.first, boxes.k_lo, boxes.k_hi, s.steps
            )
            parents = _within_budget(np.flatnonzero(mark), level[boxes.owner], s.fine_budget, d)
            if parents.size == 0:
                break
            k_lo, k_hi, keep = split(boxes.lo[parents], boxes.hi[parents])
            rep = np.repeat(parents, k_lo.shape[0] // parents.size)[keep]
            children = _reach(
                pool,
                controls,
                boxes.owner[rep],
                boxes.base[rep],
                k_lo[keep],
                k_hi[keep],
                s,
                f"refinement {r}",
                progress,
            )
            boxes = boxes.replace(parents, children)
            level = _levels(danger, mesh.fine, boxes, s.steps)
            rounds.append(_stats(f"refinement {r}", children.owner.size, level, s.steps, t0))
    per_cell = np.bincount(boxes.owner, minlength=mesh.fine.n_cells)
    return Reachability(
        levels=level,
        steps=s.steps,
        factors=mesh.factors,
        shape=mesh.fine.shape,
        boxes=int(boxes.owner.size),
        refined_cells=int((per_cell > 1).sum()),
        failed_boxes=int(boxes.failed.sum()),
        rounds=rounds,
    )


def _within_budget(parents: np.ndarray, owner_level: np.ndarray, budget: int, d: int) -> np.ndarray:
    """At most ``budget`` children: the boxes of the lowest-levelled cells first (the levels of
    all cells behind them follow theirs; measured on the kinematic grid, this recovers nearly
    all of an unlimited round's gain at half its boxes), ties in box order."""
    room = max(budget >> d, 0)
    if parents.size <= room:
        return parents
    order = np.argsort(owner_level[parents].astype(np.int64), kind="stable")
    return np.sort(parents[order[:room]])


def _levels(danger: np.ndarray, grid: Grid, b: _Boxes, steps: int) -> np.ndarray:
    return propagate(danger, grid.shape, b.owner, b.first, b.k_lo, b.k_hi, steps)


def _stats(name: str, boxes: int, level: np.ndarray, steps: int, t0: float) -> RoundStats:
    marked = int(((level >= 1) & (level <= steps)).sum())
    return RoundStats(name, boxes, marked, round(time.perf_counter() - t0, 3))
