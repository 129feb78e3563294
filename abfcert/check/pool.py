"""Running the cell pipeline over the whole grid: chunks, in a process pool, merged in order.

Results do not depend on chunk size, worker count or order: every cell's computations depend
only on that cell (fixed row batches, fixed global classification blocks), and chunk results
are concatenated in cell order. Peak memory is bounded by the chunk size, beyond compact
per-cell result arrays.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from abfcert.check.cells import ChunkResult, check_chunk
from abfcert.check.classify import BLOCK_LEVELS
from abfcert.check.grid import Grid
from abfcert.check.problem import Problem, compile_candidate
from abfcert.check.settings import Settings
from abfcert.check.witness import Witnesses
from abfcert.interval.quiet import quietly
from abfcert.schema import load_candidate

Progress = Callable[[int, int], None]

_WORKER: dict[str, object] = {}


def _init_worker(candidate_bytes: bytes, settings: Settings) -> None:
    cand = load_candidate(candidate_bytes)
    _WORKER["problem"] = compile_candidate(cand)
    _WORKER["grid"] = Grid.build(cand.domain.lo, cand.domain.hi, cand.grid.cells)
    _WORKER["settings"] = settings


@quietly
def _work(bounds: tuple[int, int]) -> ChunkResult:
    p, g, s = _WORKER["problem"], _WORKER["grid"], _WORKER["settings"]
    assert isinstance(p, Problem) and isinstance(g, Grid) and isinstance(s, Settings)
    return check_chunk(p, g, s, np.arange(bounds[0], bounds[1], dtype=np.int64))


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
        f: cat(f) for f in ChunkResult.__dataclass_fields__ if f not in ("witnesses", "searched")
    }
    return ChunkResult(
        **arrays,
        witnesses=Witnesses.concat(ws) if ws else None,
        searched=sum(x.searched for x in parts),
    )


def auto_chunk(grid: Grid, target: int = 16_384) -> int:
    """A chunk of whole slabs of the coarsest classification blocks along the first dimension
    (so no block is bounded twice by neighbouring chunks), of about ``target`` cells."""
    slab = min(BLOCK_LEVELS[0], grid.shape[0]) * int(np.prod(grid.shape[1:]))
    return slab * max(1, target // slab)


def run_cells(
    candidate_bytes: bytes,
    problem: Problem,
    grid: Grid,
    s: Settings,
    progress: Progress | None = None,
) -> ChunkResult:
    """The cell pipeline over every cell of ``grid``, in chunks, on ``s.workers`` processes."""
    total = grid.n_cells
    chunk = int(s.chunk_size) if s.chunk_size > 0 else auto_chunk(grid)
    bounds = [(a, min(a + chunk, total)) for a in range(0, total, chunk)]
    parts: list[ChunkResult] = []
    done = 0

    def record(b: tuple[int, int], res: ChunkResult) -> None:
        nonlocal done
        parts.append(res)
        done += b[1] - b[0]
        if progress:
            progress(done, total)

    if s.workers <= 1 or len(bounds) == 1:
        for b in bounds:
            record(b, check_chunk(problem, grid, s, np.arange(b[0], b[1], dtype=np.int64)))
    else:
        # fork: no re-import of the caller's __main__ (scripts without a main guard work) and
        # no start-up cost; the workers use no threads (one BLAS thread each)
        method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
        with ProcessPoolExecutor(
            max_workers=s.workers,
            mp_context=multiprocessing.get_context(method),
            initializer=_init_worker,
            initargs=(candidate_bytes, s),
        ) as pool:
            for b, res in zip(bounds, pool.map(_work, bounds), strict=True):
                record(b, res)
    return merge(parts, grid.n_dims)
