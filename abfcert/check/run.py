"""One check, top-down: preconditions, the cell pipeline over the grid, separation, the γ
condition inside {B ≥ 0}, the hidden states, then the payload.

Read it with :mod:`~abfcert.check.cells` (what happens to one cell),
:mod:`~abfcert.check.pool` (how the grid is run) and :mod:`~abfcert.check.payload` (what is
written down).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from abfcert.check import payload
from abfcert.check.cells import ChunkResult
from abfcert.check.condition import interior_failures
from abfcert.check.decisions import decode_decisions
from abfcert.check.grid import Grid
from abfcert.check.pool import Compiled, Engine, PoolRunner, Progress, run_cells, run_hidden
from abfcert.check.preconditions import check_preconditions
from abfcert.check.problem import ExternalPolicy, Problem, compile_candidate
from abfcert.check.sections import boundary_status
from abfcert.check.separation import check_box
from abfcert.check.settings import Settings
from abfcert.check.status import INSIDE, OUTSIDE, UNDECIDED, VIOLATION
from abfcert.check.witness import Witnesses
from abfcert.errors import InputError
from abfcert.interval.allocator import keep_freed_memory
from abfcert.interval.quiet import quietly
from abfcert.interval.rounding import F64
from abfcert.schema import certificate as cm
from abfcert.schema import load_candidate


@dataclass(frozen=True)
class CheckResult:
    """What a check produced: the payload (an in-toto statement) and the merged cell data."""

    statement: dict[str, object]
    predicate: cm.Predicate
    cells: ChunkResult
    problem: Problem


class _Stages:
    """Wall time per stage, and the caller's stage callback."""

    def __init__(self, callback: Callable[[str], None] | None) -> None:
        self.callback = callback
        self.seconds: dict[str, float] = {}
        self.t0 = self.t = time.perf_counter()

    def start(self, label: str) -> None:
        if self.callback:
            self.callback(label)

    def done(self, name: str) -> None:
        now = time.perf_counter()
        self.seconds[name] = round(now - self.t, 3)
        self.t = now

    def timings(self) -> cm.Timings:
        return cm.Timings(
            wall_seconds=round(time.perf_counter() - self.t0, 3), stages=dict(self.seconds)
        )


@quietly
def check_candidate(
    candidate_bytes: bytes,
    settings: Settings | None = None,
    *,
    progress: Progress | None = None,
    stage: Callable[[str], None] | None = None,
    engine: Engine | None = None,
) -> CheckResult:
    """Check a candidate (the exact file bytes) and build the certificate payload; the cell
    pipeline runs on ``engine`` (default: the process pool; the payload never depends on it)."""
    keep_freed_memory()  # before the pool forks, so the workers inherit it
    s = settings or Settings()
    if s.mode == "sampled":
        raise NotImplementedError("sampled mode: use abfcert.check.sampled.check_sampled")
    st = _Stages(stage)

    st.start("preconditions")
    cand = load_candidate(candidate_bytes)
    p = compile_candidate(cand)
    if isinstance(p.policy, ExternalPolicy):
        raise InputError(
            f"the controller {p.policy.name!r} is external: the interval mode cannot bound it "
            "(check this candidate in the sampled mode, with a driver's transitions)",
            field="candidate.controller",
        )
    grid = Grid.build(cand.domain.lo, cand.domain.hi, cand.grid.cells)
    pre = check_preconditions(p)
    st.done("preconditions")

    runner = (engine or PoolRunner)(candidate_bytes, Compiled(p, grid, s))
    try:  # one runner for the cells and the hidden-state proofs: the workers compile once
        st.start("cells")
        cells = run_cells(runner, grid, s, progress, stage)
        st.done("cells")

        st.start("separation")
        unsafe = [
            check_box(p, grid, s, b, i, unsafe=True, status=cells.status)
            for i, b in enumerate(cand.unsafe)
        ]
        initial = [
            check_box(p, grid, s, b, i, unsafe=False, status=cells.status)
            for i, b in enumerate(cand.initial)
        ]
        st.done("separation")

        gamma_failures = 0
        if p.gamma is not None:
            st.start("γ condition inside")
            gamma_failures = interior_failures(p, grid, s, cells.index[cells.status == INSIDE])[0]
            st.done("gamma")

        hidden = None
        if p.hidden:
            st.start("hidden states")
            hidden = run_hidden(runner, cells.index[np.nonzero(cells.status != OUTSIDE)[0]])
            st.done("hidden")
    finally:
        runner.close()

    outcome = payload.Outcome(
        cand, candidate_bytes, p, grid, s, pre, cells, unsafe, initial, hidden, gamma_failures
    )
    timings = payload.recorded_timings(st.timings())
    pred = payload.predicate(outcome).model_copy(update={"timings": timings})
    return CheckResult(payload.statement(cand, candidate_bytes, pred), pred, cells, p)


def uncertified_points(result: CheckResult) -> F64:
    """Counterexample states for the learner: the centre of every uncertified cell's leak hull
    and every witness point (over the domain dimensions)."""
    c = result.cells
    b_status = boundary_status(c)
    unc = (b_status == UNDECIDED) | (b_status == VIOLATION)
    return counterexample_points(
        c.leak_lo[unc], c.leak_hi[unc], c.witnesses, result.problem.dim_columns
    )


def counterexample_points(
    leak_lo: F64, leak_hi: F64, witnesses: Witnesses | None, dim_columns: tuple[int, ...]
) -> F64:
    """The centres of the given leak hulls and the proved witnesses' points (finite only)."""
    centres = 0.5 * leak_lo + 0.5 * leak_hi
    if witnesses is not None and witnesses.proved.size:
        centres = np.concatenate([centres, witnesses.fixed[:, list(dim_columns)]])
    return np.asarray(centres[np.isfinite(centres).all(axis=1)], dtype=np.float64)


__all__ = [
    "CheckResult",
    "check_candidate",
    "counterexample_points",
    "decode_decisions",
    "run_cells",
    "uncertified_points",
]
