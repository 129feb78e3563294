"""Every cell is decided once, whatever runs the tasks: an engine that drops, repeats or
misplaces a result makes the check fail loudly instead of producing a result with holes."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from builders import to_bytes
from cases import leaking_arc
from engines import wrapping

import abfcert.check.pool as pool
from abfcert.check.coverage import CoverageError, each_open_cell_once, every_cell_once
from abfcert.check.run import check_candidate
from abfcert.check.settings import Settings

ARC = to_bytes(leaking_arc(2.0, 30))  # 900 cells, 22 open after their own bound
S = Settings(chunk_size=7, workers=1)


def _phase(results: list[Any]) -> str:
    return "refine" if isinstance(results[0], tuple) else "chunk"


def _mutated(phase: str, change: Any) -> Any:
    """An engine (the in-process pool) whose results of ``phase`` pass through ``change``."""
    return wrapping(pool.PoolRunner, change=lambda r: change(r) if _phase(r) == phase else r)


MUTATIONS = {
    "dropped chunk": ("chunk", lambda r: r[:5] + r[6:]),
    "chunk repeated for another": ("chunk", lambda r: [*r[:5], r[4], *r[6:]]),
    "chunks swapped": ("chunk", lambda r: [*r[:4], r[5], r[4], *r[6:]]),
    "last chunk lost": ("chunk", lambda r: r[:-1]),
    "dropped refinement group": ("refine", lambda r: r[:1] + r[2:]),
    "refinement group repeated": ("refine", lambda r: [*r[:1], r[0], *r[2:]]),
    "refinement groups swapped": ("refine", lambda r: [r[1], r[0], *r[2:]]),
}
REFINE = Settings(chunk_size=7, workers=1, max_leaves_per_cell=1 << 18)
"""Groups of 4 open cells (LEAVES_IN_MEMORY // budget), so that there are several."""


@pytest.mark.parametrize("name", MUTATIONS)
def test_a_lost_or_misplaced_result_fails_loudly(name: str) -> None:
    phase, change = MUTATIONS[name]
    s = S if phase == "chunk" else REFINE
    with pytest.raises(CoverageError, match="once"):
        check_candidate(ARC, s, engine=_mutated(phase, change))


def test_the_refinement_has_several_groups_to_lose() -> None:
    res = check_candidate(ARC, REFINE)
    assert res.cells.opened > 2 * max(1, pool.LEAVES_IN_MEMORY // res.cells.budget)


def test_the_unmutated_engine_passes_the_check() -> None:
    ident = check_candidate(ARC, S, engine=wrapping(pool.PoolRunner)).statement
    plain = check_candidate(ARC, S).statement
    for st in (ident, plain):
        st["predicate"].pop("issued_at")  # type: ignore[index, attr-defined]
        st["predicate"].pop("timings")  # type: ignore[index, attr-defined]
    assert ident == plain


def test_the_checks_name_what_is_wrong() -> None:
    every_cell_once(np.arange(5), 5)
    with pytest.raises(CoverageError, match="2 missing, 0 repeated"):
        every_cell_once(np.array([0, 1, 4]), 5)
    with pytest.raises(CoverageError, match="0 missing, 1 repeated"):
        every_cell_once(np.array([0, 1, 1, 2, 3, 4]), 5)
    with pytest.raises(CoverageError, match="out of order"):
        every_cell_once(np.array([1, 0, 2, 3, 4]), 5)
    cells = np.array([3, 9, 12])
    each_open_cell_once(cells, [cells[:2], cells[2:]], [np.zeros(2), np.zeros(1)])
    with pytest.raises(CoverageError, match="1 missing"):
        each_open_cell_once(cells, [cells[:2]], [np.zeros(2)])
    with pytest.raises(CoverageError, match="number of decisions"):
        each_open_cell_once(cells, [cells[:2], cells[2:]], [np.zeros(1), np.zeros(1)])
