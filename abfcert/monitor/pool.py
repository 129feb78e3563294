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
from abfcert.monitor.counting import summed_area
from abfcert.monitor.mesh import Mesh
from abfcert.monitor.reach import held_controls, reach
from abfcert.schema import load_candidate

Task = tuple[F64, F64, F64 | None, F64 | None]
"""Boxes ``(lo, hi)`` and their controls; without controls the task bounds the controller."""
Result = tuple[F64, F64, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""Controls, then (for reach tasks) ``first``, ``k_lo``, ``k_hi``, ``failed``."""


@dataclass(frozen=True)
class Context:
    """What a worker needs: the compiled candidate, the monitor's grid, the dangerous cells."""

    problem: Problem
    mesh: Mesh
    danger_table: np.ndarray
    dt: float
    substeps: int
    refine_controls: bool

    @staticmethod
    def build(
        candidate: bytes,
        factors: tuple[int, ...],
        danger: np.ndarray,
        dt: float,
        substeps: int,
        refine_controls: bool,
    ) -> Context:
        cand = load_candidate(candidate)
        mesh = Mesh.build(Grid.build(cand.domain.lo, cand.domain.hi, cand.grid.cells), factors)
        table = summed_area(danger.reshape(mesh.fine.shape))
        return Context(compile_candidate(cand), mesh, table, dt, substeps, refine_controls)


_NONE = np.empty(0, dtype=bool)


def run_task(ctx: Context, task: Task) -> Result:
    """A controls task (no controls given): the saturated controller bounds of the boxes.
    A reach task: the reach of each box (:func:`abfcert.monitor.reach.reach`) with the given
    controls, intersected with the box's own bounds when ``refine_controls``."""
    lo, hi, u_lo, u_hi = task
    if u_lo is None or u_hi is None:
        c_lo, c_hi = held_controls(ctx.problem, lo, hi)
        return c_lo, c_hi, _NONE, _NONE, _NONE, _NONE
    if ctx.refine_controls:
        o_lo, o_hi = held_controls(ctx.problem, lo, hi)
        u_lo, u_hi = np.maximum(u_lo, o_lo), np.minimum(u_hi, o_hi)
    r = reach(
        ctx.problem, ctx.mesh.fine, ctx.danger_table, lo, hi, u_lo, u_hi, ctx.dt, ctx.substeps
    )
    return u_lo, u_hi, r.first, r.k_lo, r.k_hi, r.failed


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
        refine_controls: bool,
        workers: int,
    ) -> None:
        self._args = (candidate, factors, danger, dt, substeps, refine_controls)
        self._workers = workers
        self._inline: Context | None = None
        self._pool: Executor | None = None

    @property
    def context(self) -> Context:
        """The context in this process (built on first use)."""
        if self._inline is None:
            self._inline = Context.build(*self._args)
        return self._inline

    def __enter__(self) -> ChunkPool:
        if self._workers > 1:
            method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
            self._pool = ProcessPoolExecutor(
                max_workers=self._workers,
                mp_context=multiprocessing.get_context(method),
                initializer=_init,
                initargs=self._args,
            )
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
            ctx = self.context
            results: Iterator[Result] = (run_task(ctx, t) for t in tasks)
        else:
            results = self._pool.map(_work, tasks)
        for t, r in zip(tasks, results, strict=True):
            if progress is not None:
                progress(int(t[0].shape[0]))
            yield r
