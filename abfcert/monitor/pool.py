"""The monitor's process pool: every worker compiles the candidate once, then maps chunks.

Workers are forked (no re-import of the caller's ``__main__``, no start-up cost) and use one
BLAS thread each; results come back in task order, and each row's result depends on that row
only (:mod:`abfcert.monitor.reach`), so the pool never changes a result.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass
from types import TracebackType

import numpy as np

from abfcert.check.grid import Grid
from abfcert.check.problem import Problem, compile_candidate
from abfcert.interval.rounding import F64
from abfcert.monitor.controls import CellControls, cell_controls, sub_controls
from abfcert.monitor.counting import summed_area
from abfcert.monitor.mesh import Mesh
from abfcert.monitor.reach import BoxReach, reach
from abfcert.schema import load_candidate


@dataclass(frozen=True)
class Task:
    """Boxes ``[lo, hi]``; without ``cells``, bound the controller over them (base cells);
    with the controls of each box's base cell, bound the box's controls and its reach."""

    lo: F64
    hi: F64
    cells: CellControls | None = None


@dataclass(frozen=True)
class Result:
    controls: CellControls | None = None
    u_lo: F64 | None = None
    u_hi: F64 | None = None
    reach: BoxReach | None = None


@dataclass(frozen=True)
class Context:
    """What a worker needs: the compiled candidate, the monitor's grid, the dangerous cells."""

    problem: Problem
    mesh: Mesh
    danger_table: np.ndarray
    dt: float
    substeps: int

    @staticmethod
    def build(
        candidate: bytes, factors: tuple[int, ...], danger: np.ndarray, dt: float, substeps: int
    ) -> Context:
        cand = load_candidate(candidate)
        mesh = Mesh.build(Grid.build(cand.domain.lo, cand.domain.hi, cand.grid.cells), factors)
        table = summed_area(danger.reshape(mesh.fine.shape))
        return Context(compile_candidate(cand), mesh, table, dt, substeps)


def run_task(ctx: Context, task: Task) -> Result:
    """See :class:`Task`."""
    p = ctx.problem
    if task.cells is None:
        return Result(controls=cell_controls(p, task.lo, task.hi))
    u_lo, u_hi = sub_controls(p, task.cells, task.lo, task.hi)
    r = reach(
        p, ctx.mesh.fine, ctx.danger_table, task.lo, task.hi, u_lo, u_hi, ctx.dt, ctx.substeps
    )
    return Result(u_lo=u_lo, u_hi=u_hi, reach=r)


_WORKER: dict[str, Context] = {}


def _init(*args: object) -> None:
    _WORKER["ctx"] = Context.build(*args)  # type: ignore[arg-type]


def _work(task: Task) -> Result:
    return run_task(_WORKER["ctx"], task)


class ChunkPool:
    """``with ChunkPool(...) as pool: pool.map(tasks, progress)`` — inline for one worker."""

    def __init__(
        self,
        candidate: bytes,
        factors: tuple[int, ...],
        danger: np.ndarray,
        *,
        dt: float,
        substeps: int,
        workers: int,
    ) -> None:
        self._args = (candidate, factors, danger, dt, substeps)
        self._workers = workers
        self._inline: Context | None = None
        self._pool: Executor | None = None

    def __enter__(self) -> ChunkPool:
        if self._workers > 1:
            method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
            self._pool = ProcessPoolExecutor(
                max_workers=self._workers,
                mp_context=multiprocessing.get_context(method),
                initializer=_init,
                initargs=self._args,
            )
        else:
            self._inline = Context.build(*self._args)
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)

    def map(
        self, tasks: Sequence[Task], progress: Callable[[int], None] | None = None
    ) -> Iterator[Result]:
        """Results in task order; ``progress(rows)`` after each task."""
        if self._pool is None:
            ctx = self._inline
            assert ctx is not None
            results: Iterator[Result] = (run_task(ctx, t) for t in tasks)
        else:
            results = self._pool.map(_work, tasks)
        for t, r in zip(tasks, results, strict=True):
            if progress is not None:
                progress(int(t.lo.shape[0]))
            yield r
