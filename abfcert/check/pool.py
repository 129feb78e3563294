"""Running the cell pipeline over the whole grid: chunks, in a process pool, merged in order.

Results do not depend on chunk size, worker count or order: every cell's computations depend
only on that cell (fixed row batches, fixed global classification blocks), and chunk results
are concatenated in cell order. Peak memory is bounded by the chunk size, beyond compact
per-cell result arrays.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Protocol, TypeVar

import numpy as np

from abfcert.check.bisect import LEAVES_IN_MEMORY
from abfcert.check.cells import ChunkResult, Refined, apply_refined, check_chunk, refine_cells
from abfcert.check.classify import BLOCK_LEVELS
from abfcert.check.coverage import each_open_cell_once, every_cell_once
from abfcert.check.grid import Grid
from abfcert.check.hidden import HiddenResult, check_hidden
from abfcert.check.problem import Problem, compile_candidate
from abfcert.check.settings import Settings
from abfcert.check.status import UNDECIDED
from abfcert.check.witness import Witnesses
from abfcert.interval.quiet import quiet, quietly
from abfcert.schema import load_candidate

Progress = Callable[[int, int], None]
Done = Callable[[int], None]
"""Called with a task's position as it completes (in any order)."""
T = TypeVar("T")
R = TypeVar("R")


@dataclass(frozen=True)
class Compiled:
    """What every task reads: the compiled problem, its grid and the settings. Each worker
    builds its own from the candidate bytes (:func:`compile_state`), once."""

    problem: Problem
    grid: Grid
    settings: Settings


def compile_state(candidate_bytes: bytes, settings: Settings) -> Compiled:
    """The compiled problem of a worker, from the exact candidate bytes."""
    cand = load_candidate(candidate_bytes)
    grid = Grid.build(cand.domain.lo, cand.domain.hi, cand.grid.cells)
    return Compiled(compile_candidate(cand), grid, settings)


@quietly
def chunk_task(c: Compiled, bounds: tuple[int, int]) -> ChunkResult:
    """Phase 1 on the base cells ``bounds[0] ≤ i < bounds[1]``."""
    idx = np.arange(bounds[0], bounds[1], dtype=np.int64)
    return check_chunk(c.problem, c.grid, c.settings, idx)


def refine_task(c: Compiled, args: tuple[np.ndarray, int]) -> tuple[np.ndarray, Refined]:
    """Phase 2 on the open boundary cells ``args[0]`` with the leaf budget ``args[1]``; the
    cells are echoed back so that the caller can prove each open cell was refined once."""
    with quiet():
        return args[0], refine_cells(c.problem, c.grid, c.settings, args[0], args[1])


@quietly
def hidden_task(c: Compiled, cells: np.ndarray) -> HiddenResult:
    """The hidden-box face proofs over the base cells ``cells``."""
    return check_hidden(c.problem, c.grid, c.settings, cells)


HIDDEN_CHUNK = 512
"""Base cells per hidden-state task (each cell's face proofs depend on that cell only)."""


def run_hidden(runner: Runner, cells: np.ndarray) -> HiddenResult:
    """:func:`~abfcert.check.hidden.check_hidden` over ``cells``, chunked on ``runner`` (the
    one the cells ran on, so its workers are reused); the counts are sums over chunks, so they
    do not depend on the chunking."""
    tasks = [cells[a : a + HIDDEN_CHUNK] for a in range(0, cells.size, HIDDEN_CHUNK)]
    parts = runner.map(hidden_task, tasks)
    return HiddenResult(
        all(h.proved for h in parts),
        sum(h.faces_checked for h in parts),
        sum(h.failed for h in parts),
        sum(h.proven_outward for h in parts),
    )


class Runner(Protocol):
    """Maps a task function over tasks and returns the results in task order."""

    def map(
        self, fn: Callable[[Compiled, T], R], tasks: Sequence[T], done: Done | None = None
    ) -> list[R]: ...

    def close(self) -> None: ...


Engine = Callable[[bytes, Compiled], Runner]
"""Makes the runner of one check from the candidate bytes and this process's compiled state:
:class:`PoolRunner` by default, :mod:`abfcert.check.cluster` for Dask. The engine is an
execution detail: results never depend on it (every engine runs the same tasks)."""

_WORKER: dict[str, Compiled] = {}


def _init_worker(candidate_bytes: bytes, settings: Settings) -> None:
    _WORKER["state"] = compile_state(candidate_bytes, settings)


def _pooled(fn: Callable[[Compiled, T], R], task: T) -> R:
    return fn(_WORKER["state"], task)


_EMPTY: dict[str, tuple[tuple[int, ...], type]] = {
    "index": ((0,), np.int64),
    "status": ((0,), np.uint8),
    "b_index": ((0,), np.int64),
    "zero": ((0,), np.bool_),
    "zero_pair": ((0,), np.int16),
    "orient": ((0,), np.int8),
    "leaves": ((0,), np.int64),
    "enclosure_failed": ((0,), np.int64),
    "witness_cells": ((0,), np.int64),
    "enclosure_proven": ((0,), np.int64),
    "depth": ((0,), np.int16),
    "exhausted": ((0,), np.bool_),
    "witness_levels": ((0,), np.int16),
}
"""The empty value of every array field of :class:`ChunkResult` that is not float (n, )."""


def merge(parts: list[ChunkResult], d: int) -> ChunkResult:
    """The chunks' results concatenated in cell order."""

    def cat(name: str) -> np.ndarray:
        arrs = [getattr(x, name) for x in parts]
        if arrs:
            return np.concatenate(arrs)
        shape, dtype = _EMPTY.get(name, ((0, d) if name.startswith("leak_") else (0,), np.float64))
        return np.empty(shape, dtype=dtype)

    ws = [x.witnesses for x in parts if x.witnesses is not None and x.witnesses.proved.size]
    arrays = {
        f: cat(f)
        for f in ChunkResult.__dataclass_fields__
        if f not in ("witnesses", "searched", "budget", "opened", "enclosure_leaves")
    }
    return ChunkResult(
        **arrays,  # type: ignore[arg-type]
        witnesses=Witnesses.concat(ws) if ws else None,
        searched=sum(x.searched for x in parts),
        enclosure_leaves=sum(x.enclosure_leaves for x in parts),
    )


def auto_chunk(grid: Grid, target: int = 16_384) -> int:
    """A chunk of whole slabs of the coarsest classification blocks along the first dimension
    (so no block is bounded twice by neighbouring chunks), of about ``target`` cells."""
    slab = min(BLOCK_LEVELS[0], grid.shape[0]) * int(np.prod(grid.shape[1:]))
    return slab * max(1, target // slab)


def per_cell_budget(s: Settings, n_open: int) -> int:
    """The leaf budget of each open cell: the per-cell one, or the global one shared equally
    over the ``n_open`` cells (whichever is smaller; a global budget of 0 is none). Depends on
    the grid's results only, never on chunking."""
    if s.max_leaves_total <= 0:
        return s.max_leaves_per_cell
    return max(1, min(s.max_leaves_per_cell, s.max_leaves_total // max(1, n_open)))


def _groups(open_rows: np.ndarray, budget: int) -> list[np.ndarray]:
    """Open cells in groups holding at most LEAVES_IN_MEMORY leaves at once."""
    size = max(1, LEAVES_IN_MEMORY // budget)
    return [open_rows[a : a + size] for a in range(0, open_rows.size, size)]


class PoolRunner:
    """The default engine: in this process, or on a pool of ``settings.workers`` forked
    workers that compiled the candidate once (started at the first parallel map)."""

    def __init__(self, candidate_bytes: bytes, state: Compiled) -> None:
        self.state = state
        self.init_args = (candidate_bytes, state.settings)
        self.pool: ProcessPoolExecutor | None = None

    def map(
        self, fn: Callable[[Compiled, T], R], tasks: Sequence[T], done: Done | None = None
    ) -> list[R]:
        if self.state.settings.workers <= 1 or len(tasks) <= 1:
            return _in_order((fn(self.state, t) for t in tasks), done)
        if self.pool is None:
            # fork: no re-import of the caller's __main__ (scripts without a main guard work)
            # and no start-up cost; the workers use no threads (one BLAS thread each)
            method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
            self.pool = ProcessPoolExecutor(
                max_workers=self.state.settings.workers,
                mp_context=multiprocessing.get_context(method),
                initializer=_init_worker,
                initargs=self.init_args,
            )
        futures = [self.pool.submit(_pooled, fn, t) for t in tasks]
        try:
            return _in_order((f.result() for f in futures), done)
        finally:  # after a failure (or ^C), the tasks not yet started never start
            for f in futures:
                f.cancel()

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown()


def _in_order(results: Iterable[R], done: Done | None) -> list[R]:
    """The results, taken one at a time (so that ``done`` reports each as it arrives)."""
    out = []
    for i, r in enumerate(results):
        out.append(r)
        if done:
            done(i)
    return out


def _tally(progress: Progress | None, sizes: list[int]) -> Done | None:
    """A :data:`Done` callback reporting the cells of the tasks completed so far."""
    if progress is None:
        return None
    total, seen = sum(sizes), [0]

    def done(i: int) -> None:
        seen[0] += sizes[i]
        progress(seen[0], total)

    return done


def run_cells(
    runner: Runner,
    grid: Grid,
    s: Settings,
    progress: Progress | None = None,
    stage: Callable[[str], None] | None = None,
) -> ChunkResult:
    """The cell pipeline over every cell of ``grid``: steps 1, 2, 5 chunk by chunk, then the
    refinement and search of the cells left open, in groups; on ``runner`` (the caller makes
    it from an engine and closes it). Fails loudly unless every cell was decided, and every
    open cell refined, exactly once."""
    total = grid.n_cells
    chunk = int(s.chunk_size) if s.chunk_size > 0 else auto_chunk(grid)
    bounds = [(a, min(a + chunk, total)) for a in range(0, total, chunk)]
    parts = runner.map(chunk_task, bounds, _tally(progress, [b - a for a, b in bounds]))
    cells = merge(parts, grid.n_dims)
    every_cell_once(cells.index, total)
    refine_open(cells, s, runner, progress, stage)
    return cells


def refine_open(
    cells: ChunkResult,
    s: Settings,
    runner: Runner,
    progress: Progress | None = None,
    stage: Callable[[str], None] | None = None,
) -> None:
    """Refine and search the boundary cells their own bound left open (in place)."""
    b_status = cells.status[np.searchsorted(cells.index, cells.b_index)]
    open_rows = np.nonzero(b_status == UNDECIDED)[0]
    if open_rows.size == 0 or s.near_boundary_only:
        return
    budget = per_cell_budget(s, open_rows.size)
    cells.budget, cells.opened = budget, int(open_rows.size)
    if stage:
        stage(f"refining {open_rows.size:,} open cells")
    groups = _groups(open_rows, budget)
    tasks = [(cells.b_index[g], budget) for g in groups]
    echoed = runner.map(refine_task, tasks, _tally(progress, [g.size for g in groups]))
    found = [r for _, r in echoed]
    each_open_cell_once(cells.b_index[open_rows], [c for c, _ in echoed], [r.status for r in found])
    for g, r in zip(groups, found, strict=True):
        apply_refined(cells, g, r)
    ws = [r.witnesses for r in found if r.witnesses is not None and r.witnesses.proved.size]
    cells.witnesses = Witnesses.concat(ws) if ws else None
    cells.witness_cells = np.concatenate([r.witness_cells for r in found])
    cells.witness_levels = np.concatenate([r.witness_levels for r in found])
    cells.searched = sum(r.searched for r in found)
