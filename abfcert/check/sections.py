"""The certificate's result sections, each built by a small pure function from what the check
computed: counts, ε, leaking regions with their witnesses, separation, enclosure, hidden
states, the cross-check and the preconditions."""

from __future__ import annotations

import numpy as np

from abfcert.check.cells import ChunkResult
from abfcert.check.epsilon import AREA_NOTE, EpsilonResult
from abfcert.check.grid import Grid
from abfcert.check.hidden import HiddenResult, recorded_outside_share
from abfcert.check.preconditions import PreconditionReport
from abfcert.check.problem import Problem
from abfcert.check.regions import leaking_regions
from abfcert.check.separation import BoxResult, sample_share
from abfcert.check.settings import Settings
from abfcert.check.status import CERTIFIED, INSIDE, OUTSIDE, UNDECIDED, VIOLATION
from abfcert.interval.rounding import F64
from abfcert.schema import certificate as cm
from abfcert.schema.candidate import Candidate, PointSet

MAX_REGIONS = 50
MAX_LISTED_CELLS = 100


def finite_or_none(x: float | None) -> float | None:
    if x is None or not np.isfinite(x):
        return None
    return float(x)


def hex_or_none(x: float | None) -> str | None:
    return None if x is None else float(x).hex()


def boundary_status(cells: ChunkResult) -> np.ndarray:
    """The decision of every boundary candidate (aligned with ``cells.b_index``)."""
    if not cells.b_index.size:
        return np.empty(0, np.uint8)
    return cells.status[np.searchsorted(cells.index, cells.b_index)]


def status_counts(status: np.ndarray) -> dict[int, int]:
    return {k: int((status == k).sum()) for k in range(5)}


def counts(cells: ChunkResult, b_status: np.ndarray) -> cm.Counts:
    n = status_counts(cells.status)
    return cm.Counts(
        outside=n[OUTSIDE],
        inside=n[INSIDE],
        boundary=n[CERTIFIED] + n[UNDECIDED] + n[VIOLATION],
        certified=n[CERTIFIED],
        certified_with_zero=int(((b_status == CERTIFIED) & cells.zero).sum()),
        uncertified=n[UNDECIDED] + n[VIOLATION],
        undecided=n[UNDECIDED],
        violation=n[VIOLATION],
        proven_zero=int(cells.zero.sum()),
        searched=cells.searched,
    )


def epsilon(eps: EpsilonResult, dims: tuple[str, ...]) -> cm.Epsilon:
    return cm.Epsilon(
        cells=eps.cells,
        numerator=eps.numerator,
        denominator=eps.denominator,
        per_class=[
            cm.ClassEpsilon(
                axis=c.axis,
                dim=dims[c.axis],
                uncertified=c.uncertified,
                denominator=c.denominator,
                epsilon=c.epsilon,
            )
            for c in eps.per_class
        ],
        verdict_value=eps.verdict_value,
        area_estimate=eps.area,
        area_note=AREA_NOTE,
    )


def _floats(x: F64) -> list[float]:
    return [float(v) for v in x]


def _hexes(x: F64) -> list[str]:
    return [float(v).hex() for v in x]


def witnesses(p: Problem, cells: ChunkResult) -> list[cm.Witness]:
    """Every proven violation with its evidence (floats and their hex for re-proving)."""
    w = cells.witnesses
    if w is None:
        return []
    others = [i for i in range(len(p.variables)) if i not in p.dim_columns]
    return [
        cm.Witness(
            cell=int(cells.witness_cells[k]),
            box=cm.Box(lo=_floats(w.box_lo[k]), hi=_floats(w.box_hi[k])),
            p_minus=_floats(w.p_minus[k]),
            p_plus=_floats(w.p_plus[k]),
            fixed={p.variables[i]: float(w.fixed[k, i]) for i in others},
            lie_upper=float(w.lie_upper[k]),
            lie_upper_hex=float(w.lie_upper[k]).hex(),
            p_minus_hex=_hexes(w.p_minus[k]),
            p_plus_hex=_hexes(w.p_plus[k]),
            box_hex=[_hexes(w.box_lo[k]), _hexes(w.box_hi[k])],
            level=int(cells.witness_levels[k]) if cells.witness_levels.size else 0,
        )
        for k in range(w.proved.size)
    ]


def regions(
    cells: ChunkResult,
    b_status: np.ndarray,
    grid: Grid,
    denominator: int,
    witness_records: list[cm.Witness],
) -> tuple[list[cm.LeakingRegion], int]:
    """The largest leaking regions (connected uncertified cells), and how many there are."""
    unc = (b_status == UNDECIDED) | (b_status == VIOLATION)
    found = leaking_regions(
        cells.b_index[unc],
        grid.shape,
        cells.leak_lo[unc],
        cells.leak_hi[unc],
        cells.lie_lo[unc],
        b_status[unc] == VIOLATION,
    )
    by_cell = {w.cell: w for w in witness_records}
    records = [
        cm.LeakingRegion(
            id=i + 1,
            cells=int(r.cells.size),
            share_of_boundary=(r.cells.size / denominator) if denominator else 0.0,
            box=cm.Box(lo=_floats(r.box_lo), hi=_floats(r.box_hi)),
            worst_lie_lower=finite_or_none(r.worst),
            proven=r.proven,
            witness=by_cell.get(r.witness_cell) if r.witness_cell is not None else None,
        )
        for i, r in enumerate(found[:MAX_REGIONS])
    ]
    return records, len(found)


def box_check(r: BoxResult) -> cm.BoxCheck:
    return cm.BoxCheck(
        index=r.index,
        cells=r.cells,
        proved=r.proved,
        failed_cells=r.failed_cells,
        worst_bound=finite_or_none(r.worst),
        worst_bound_hex=hex_or_none(r.worst),
        failing_cells=list(r.failing),
        proven_failures=r.proven,
        leaves_examined=r.leaves,
    )


def _points(ps: PointSet | None, dims: tuple[str, ...]) -> F64:
    if ps is None or not ps.points or any(d not in ps.dims for d in dims):
        return np.empty((0, len(dims)))
    arr = np.array(ps.points, dtype=np.float64)
    return arr[:, [ps.dims.index(d) for d in dims]]


def separation(
    cand: Candidate,
    p: Problem,
    counts_: cm.Counts,
    total: int,
    unsafe: list[BoxResult],
    initial: list[BoxResult],
) -> cm.Separation:
    """The sign proofs on the unsafe and initial boxes, the sample statistics and the volume
    share of {B ≥ 0}."""
    safe_pts = _points(cand.samples.safe_holdout, p.dims)
    unsafe_pts = _points(cand.samples.unsafe, p.dims)
    inside, boundary = counts_.inside, counts_.boundary
    return cm.Separation(
        proved=all(r.proved for r in unsafe + initial),
        unsafe=[box_check(r) for r in unsafe],
        initial=[box_check(r) for r in initial],
        safe_holdout_inside=cm.SampleStats(
            count=int(safe_pts.shape[0]), share=sample_share(p, safe_pts, inside=True)
        ),
        unsafe_samples_outside=cm.SampleStats(
            count=int(unsafe_pts.shape[0]), share=sample_share(p, unsafe_pts, inside=False)
        ),
        volume_share_lower=inside / total,
        volume_share_upper=(inside + boundary) / total,
        volume_share_estimate=(inside + 0.5 * boundary) / total,
    )


def enclosure(cells: ChunkResult, grid: Grid) -> cm.Enclosure:
    interior = int(np.prod([max(n - 2, 0) for n in grid.shape]))
    worst = cells.enclosure_worst
    return cm.Enclosure(
        rule="B_U < 0 proved on every cell touching the domain boundary",
        proved=cells.enclosure_failed.size == 0,
        cells_checked=grid.n_cells - interior,  # cells with an index at 0 or n − 1 somewhere
        failed=int(cells.enclosure_failed.size),
        worst_upper=finite_or_none(float(worst.max())) if worst.size else None,
        failing_cells=[int(i) for i in cells.enclosure_failed[:MAX_LISTED_CELLS]],
        proven_failures=int(cells.enclosure_proven.size),
        proven_cells=[int(i) for i in np.sort(cells.enclosure_proven)[:MAX_LISTED_CELLS]],
        leaves_examined=cells.enclosure_leaves,
    )


NEAREST_ASSUMPTION = (
    "assumes at each boundary cell the hidden states are those of its nearest recorded full "
    "state (the sampled mode's premise; H is not used and its invariance not checked)"
)


def hidden(
    cand: Candidate, p: Problem, res: HiddenResult | None, *, sampled: bool = False
) -> tuple[cm.Hidden, list[str]]:
    """The hidden-state section and the assumptions it leaves unproved. The sampled mode
    rests on the nearest recorded hidden state, not on H, and names that premise."""
    if not p.hidden:
        none = cm.Hidden(
            applies=False,
            proved=None,
            dims=[],
            box=None,
            faces_checked=0,
            failed=0,
            recorded_outside_share=None,
            assumption=None,
        )
        return none, []
    assert cand.hidden is not None and res is not None
    fs = cand.samples.full_states
    share = None
    if fs is not None and fs.points and all(h in fs.dims for h in p.hidden):
        share = recorded_outside_share(p, np.array(fs.points), list(fs.dims), None)
    assumption = None
    if sampled:
        assumption = NEAREST_ASSUMPTION
    elif not res.proved:
        seen = (
            "no recorded full states to compare"
            if share is None
            else f"{100 * share:.2f} % of recorded states lie outside H"
        )
        assumption = f"assumes the hidden states stay in H (not proved; {seen})"
    record = cm.Hidden(
        applies=True,
        proved=res.proved,
        dims=list(cand.hidden.dims),
        box=cm.Box(lo=list(cand.hidden.lo), hi=list(cand.hidden.hi)),
        faces_checked=res.faces_checked,
        failed=res.failed,
        recorded_outside_share=share,
        assumption=assumption,
        proven_outward=res.proven_outward,
    )
    return record, [] if assumption is None else [assumption]


def cross_check(cand: Candidate, pre: PreconditionReport) -> cm.CrossCheck:
    cc = pre.cross_check
    return cm.CrossCheck(
        performed=cc is not None,
        passed=None if cc is None else cc.passed,
        model=cand.system.model,
        reason=pre.cross_check_reason,
        items=[] if cc is None else [cm.CrossCheckItem(**c.to_dict()) for c in cc.checks],
    )


def preconditions(pre: PreconditionReport) -> cm.Preconditions:
    return cm.Preconditions(
        passed=True,
        barrier_c1=True,
        side_conditions=[
            cm.SideCondition(
                description=r.condition.describe(), proved=r.proved, boxes=r.boxes_used
            )
            for r in pre.side_conditions
        ],
        notes=[
            "barrier activations are C¹ (schema)",
            "unsafe and initial boxes are non-empty and inside the domain (schema)",
        ],
    )


def refinement(cells: ChunkResult, s: Settings) -> cm.Refinement:
    """How far each boundary cell was refined, and where the leaf budget stopped it."""
    depth = cells.depth if cells.depth.size else np.zeros(cells.b_index.size, dtype=np.int16)
    exhausted = (
        cells.exhausted if cells.exhausted.size else np.zeros(cells.b_index.size, dtype=bool)
    )
    stopped = np.sort(cells.b_index[exhausted])
    return cm.Refinement(
        max_depth=s.depth,
        leaf_budget_per_cell=cells.budget or s.max_leaves_per_cell,
        leaf_budget_total=s.max_leaves_total,
        open_cells=cells.opened,
        leaves_examined=int(cells.leaves.sum()),
        depth_needed=[int(c) for c in np.bincount(depth.astype(np.int64), minlength=1)],
        budget_exhausted=int(stopped.size),
        budget_exhausted_cells=[int(c) for c in stopped[:MAX_LISTED_CELLS]],
        searched_cells=cells.searched,
    )
