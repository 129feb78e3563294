"""``verify --recheck-sample N``: re-run a seeded sample of a certificate's boundary cells.

A full re-check costs what the check cost — most of an hour for a 5-D grid. Every boundary
cell is decided on its own (its own bound, then its own refinement within the recorded per-cell
leaf budget, its search replayed from the recorded witness depths), so any subset of cells can
be re-run alone and must reproduce the recorded decisions exactly. This re-runs ``N`` cells
drawn uniformly (seeded) from the boundary cells, re-proves the recorded witnesses among them,
and compares. If a fraction q of the recorded decisions were wrong, a sample of N would miss all
of them with probability (1 − q)^N: 200 cells find a 1.5 % corruption 95 % of the time. It is
evidence, not a proof; the finding says how many cells it covered.
"""

from __future__ import annotations

import numpy as np

from abfcert.check.cells import check_chunk, refine_cells
from abfcert.check.decisions import decode_decisions
from abfcert.check.findings import Finding
from abfcert.check.grid import Grid
from abfcert.check.problem import compile_candidate
from abfcert.check.recheck import recorded_settings, reprove_witnesses
from abfcert.check.status import CERTIFIED, UNDECIDED, VIOLATION
from abfcert.errors import InputError
from abfcert.interval.quiet import quietly
from abfcert.schema import certificate as cm
from abfcert.schema import load_candidate


def sample_cells(status: np.ndarray, n: int, seed: int) -> np.ndarray:
    """``n`` boundary cells (sorted flat indices) drawn without replacement, seeded."""
    boundary = np.nonzero((status == CERTIFIED) | (status == UNDECIDED) | (status == VIOLATION))[0]
    k = min(n, boundary.size)
    pick = np.random.default_rng(seed).choice(boundary.size, size=k, replace=False)
    return np.sort(boundary[pick])


@quietly
def recheck_sample(
    pred: cm.Predicate, candidate_bytes: bytes, n: int, *, seed: int = 0
) -> list[Finding]:
    """Re-run ``n`` sampled boundary cells with the recorded settings and compare."""
    st = pred.settings
    if st.mode != "interval":
        raise InputError(
            "--recheck-sample re-runs interval-mode cells; a sampled-mode certificate "
            "re-checks whole from its transitions (--recheck --transitions)"
        )
    if float(st.tau).hex() != st.tau_hex:
        return [Finding("recheck sample: settings", False, "tau and tau_hex disagree")]
    cand = load_candidate(candidate_bytes)
    p = compile_candidate(cand)
    grid = Grid.build(cand.domain.lo, cand.domain.hi, cand.grid.cells)
    recorded = decode_decisions(pred.decisions, grid.n_cells)
    cells = sample_cells(recorded, n, seed)
    if cells.size == 0:
        return [Finding("recheck sample: decisions", True, "no boundary cells to sample")]
    chosen = set(cells.tolist())
    witnesses = [w for w in pred.witnesses if w.cell in chosen]
    s = recorded_settings(st, 1, witnesses)
    chunk = check_chunk(p, grid, s, cells)
    status = chunk.status.copy()
    open_rows = np.nonzero(status == UNDECIDED)[0]
    if open_rows.size:
        rec = pred.refinement
        budget = st.max_leaves_per_cell if rec is None else rec.leaf_budget_per_cell
        if not 1 <= budget <= st.max_leaves_per_cell:
            return [
                Finding(
                    "recheck sample: settings",
                    False,
                    f"recorded per-cell budget {budget} outside [1, {st.max_leaves_per_cell}]",
                )
            ]
        r = refine_cells(p, grid, s, cells[open_rows], budget)
        status[open_rows] = r.status
    full = recorded.copy()
    full[cells] = status
    out = []
    if witnesses:
        found, proved = reprove_witnesses(p, witnesses, full)
        out.append(Finding("recheck sample: witnesses", found.passed, found.detail))
        full[proved] = VIOLATION
    agree = full[cells] == recorded[cells]
    out.append(
        Finding(
            "recheck sample: decisions",
            bool(agree.all()),
            f"{int(agree.sum())} of {cells.size} sampled boundary cells (seed {seed}) re-decided "
            f"as recorded"
            + ("" if agree.all() else f"; first differing cell {int(cells[~agree][0])}"),
        )
    )
    return out
