"""Orchestration: chunks (in a process pool), then the global results and the payload.

Results do not depend on chunk size, worker count or order: every cell's computations depend
only on that cell (fixed row batches), and chunk results are concatenated in cell order.
Peak memory is bounded by the chunk size, beyond compact per-cell result arrays.
"""

from __future__ import annotations

import base64
import hashlib
import multiprocessing
import time
import zlib
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from datetime import UTC, datetime

import numpy as np

from abfcert.check.cells import (
    CERTIFIED,
    INSIDE,
    OUTSIDE,
    STATUS_NAMES,
    UNDECIDED,
    VIOLATION,
    ChunkResult,
    check_chunk,
)
from abfcert.check.environment import dependency_versions, environment, fingerprint
from abfcert.check.epsilon import AREA_NOTE, compute_epsilon
from abfcert.check.grid import Grid
from abfcert.check.hidden import HiddenResult, check_hidden, recorded_outside_share
from abfcert.check.preconditions import PreconditionReport, check_preconditions
from abfcert.check.problem import Problem, compile_candidate
from abfcert.check.regions import leaking_regions
from abfcert.check.separation import BoxResult, check_box, sample_share
from abfcert.check.settings import Settings
from abfcert.check.verdict import claim_sentence, decide
from abfcert.check.witness import Witnesses
from abfcert.interval.allocator import keep_freed_memory
from abfcert.interval.batching import BATCH_ROWS
from abfcert.interval.rounding import F64
from abfcert.schema import certificate as cm
from abfcert.schema import load_candidate, sha256_hex
from abfcert.schema.candidate import Candidate

Progress = Callable[[int, int], None]
ROUNDING = (
    "float64 round-to-nearest with a-priori outward error bounds (midpoint-radius products, "
    "γ_n terms; 2^-44 relative slack on library transcendentals)"
)
MAX_REGIONS = 50
MAX_ZERO_SAMPLE = 2000
HIST_BINS = 40


@dataclass(frozen=True)
class CheckResult:
    """What a check produced: the payload (an in-toto statement) and the merged cell data."""

    statement: dict[str, object]
    predicate: cm.Predicate
    cells: ChunkResult
    problem: Problem


# ------------------------------------------------------------------------------ workers
_WORKER: dict[str, object] = {}


def _init_worker(candidate_bytes: bytes, settings: Settings) -> None:
    cand = load_candidate(candidate_bytes)
    p = compile_candidate(cand)
    _WORKER["problem"] = p
    _WORKER["grid"] = Grid.build(cand.domain.lo, cand.domain.hi, cand.grid.cells)
    _WORKER["settings"] = settings


def _work(bounds: tuple[int, int]) -> ChunkResult:
    p = _WORKER["problem"]
    g = _WORKER["grid"]
    s = _WORKER["settings"]
    assert isinstance(p, Problem) and isinstance(g, Grid) and isinstance(s, Settings)
    return check_chunk(p, g, s, np.arange(bounds[0], bounds[1], dtype=np.int64))


def _merge(parts: list[ChunkResult], d: int) -> ChunkResult:
    def cat(name: str, empty: np.ndarray) -> np.ndarray:
        arrs = [getattr(x, name) for x in parts]
        return np.concatenate(arrs) if arrs else empty

    ws = [x.witnesses for x in parts if x.witnesses is not None and x.witnesses.proved.size]
    merged_w = None
    if ws:
        merged_w = Witnesses(
            *(np.concatenate([getattr(w, f) for w in ws]) for f in Witnesses.__dataclass_fields__)
        )
    e1 = np.empty(0)
    return ChunkResult(
        index=cat("index", np.empty(0, dtype=np.int64)),
        status=cat("status", np.empty(0, dtype=np.uint8)),
        b_index=cat("b_index", np.empty(0, dtype=np.int64)),
        zero=cat("zero", np.empty(0, dtype=bool)),
        zero_pair=cat("zero_pair", np.empty(0, dtype=np.int16)),
        b_lo=cat("b_lo", e1),
        b_hi=cat("b_hi", e1),
        lie_lo=cat("lie_lo", e1),
        orient=cat("orient", np.empty(0, dtype=np.int8)),
        area_total=cat("area_total", e1),
        area_leak=cat("area_leak", e1),
        leaves=cat("leaves", np.empty(0, dtype=np.int64)),
        leak_lo=cat("leak_lo", np.empty((0, d))),
        leak_hi=cat("leak_hi", np.empty((0, d))),
        enclosure_failed=cat("enclosure_failed", np.empty(0, dtype=np.int64)),
        enclosure_worst=cat("enclosure_worst", e1),
        witness_cells=cat("witness_cells", np.empty(0, dtype=np.int64)),
        witnesses=merged_w,
        searched=sum(x.searched for x in parts),
    )


def auto_chunk(grid: Grid, target: int = 16_384) -> int:
    """A chunk of whole slabs of the coarsest classification blocks along the first dimension
    (so no block is bounded twice by neighbouring chunks), of about ``target`` cells."""
    from abfcert.check.cells import BLOCK_LEVELS

    slab = min(BLOCK_LEVELS[0], grid.shape[0]) * int(np.prod(grid.shape[1:]))
    return slab * max(1, target // slab)


def run_cells(
    candidate_bytes: bytes,
    problem: Problem,
    grid: Grid,
    s: Settings,
    progress: Progress | None = None,
) -> ChunkResult:
    total = grid.n_cells
    chunk = int(s.chunk_size) if s.chunk_size > 0 else auto_chunk(grid)
    bounds = [(a, min(a + chunk, total)) for a in range(0, total, chunk)]
    parts: list[ChunkResult] = []
    done = 0
    if s.workers <= 1 or len(bounds) == 1:
        for b in bounds:
            parts.append(check_chunk(problem, grid, s, np.arange(b[0], b[1], dtype=np.int64)))
            done += b[1] - b[0]
            if progress:
                progress(done, total)
    else:
        # fork: no re-import of the caller's __main__ (scripts without a main guard work) and
        # no start-up cost; the workers use no threads (one BLAS thread each)
        method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
        ctx = multiprocessing.get_context(method)
        with ProcessPoolExecutor(
            max_workers=s.workers,
            mp_context=ctx,
            initializer=_init_worker,
            initargs=(candidate_bytes, s),
        ) as pool:
            for b, res in zip(bounds, pool.map(_work, bounds), strict=True):
                parts.append(res)
                done += b[1] - b[0]
                if progress:
                    progress(done, total)
    return _merge(parts, grid.n_dims)


# ------------------------------------------------------------------------------ helpers
def _hex(x: float | None) -> str | None:
    return None if x is None else float(x).hex()


def _f(x: float | None) -> float | None:
    if x is None or not np.isfinite(x):
        return None
    return float(x)


def _histogram(values: F64) -> cm.Histogram:
    v = values[np.isfinite(values)]
    if v.size == 0:
        return cm.Histogram(edges=[], counts=[], below=0, above=0)
    lo, hi = float(v.min()), float(v.max())
    pad = 1e-6 * max(1.0, abs(lo), abs(hi))
    if hi - lo < pad:
        lo, hi = lo - pad, hi + pad
    counts, edges = np.histogram(v, bins=HIST_BINS, range=(lo, hi))
    return cm.Histogram(
        edges=[float(e) for e in edges], counts=[int(c) for c in counts], below=0, above=0
    )


def _witness_records(p: Problem, cells: ChunkResult) -> list[cm.Witness]:
    w = cells.witnesses
    if w is None:
        return []
    out = []
    others = [i for i in range(len(p.variables)) if i not in p.dim_columns]
    for k in range(w.proved.size):
        fixed = {p.variables[i]: float(w.fixed[k, i]) for i in others}
        out.append(
            cm.Witness(
                cell=int(cells.witness_cells[k]),
                box=cm.Box(lo=[float(x) for x in w.box_lo[k]], hi=[float(x) for x in w.box_hi[k]]),
                p_minus=[float(x) for x in w.p_minus[k]],
                p_plus=[float(x) for x in w.p_plus[k]],
                fixed=fixed,
                lie_upper=float(w.lie_upper[k]),
                lie_upper_hex=float(w.lie_upper[k]).hex(),
                p_minus_hex=[float(x).hex() for x in w.p_minus[k]],
                p_plus_hex=[float(x).hex() for x in w.p_plus[k]],
                box_hex=[
                    [float(x).hex() for x in w.box_lo[k]],
                    [float(x).hex() for x in w.box_hi[k]],
                ],
            )
        )
    return out


def _digest(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def _decisions(status: np.ndarray) -> cm.Decisions:
    raw = status.astype(np.uint8).tobytes()
    return cm.Decisions(
        codes={n: i for i, n in enumerate(STATUS_NAMES)},
        data=base64.b64encode(zlib.compress(raw, 9)).decode("ascii"),
        sha256=hashlib.sha256(raw).hexdigest(),
    )


def decode_decisions(d: cm.Decisions, total: int) -> np.ndarray:
    """The per-cell status codes of a certificate (C order)."""
    raw = zlib.decompress(base64.b64decode(d.data, validate=True), bufsize=total)
    return np.frombuffer(raw, dtype=np.uint8)


# ------------------------------------------------------------------------------ the check
def check_candidate(
    candidate_bytes: bytes,
    settings: Settings | None = None,
    *,
    progress: Progress | None = None,
    stage: Callable[[str], None] | None = None,
) -> CheckResult:
    """Check a candidate (the exact file bytes) and build the certificate payload."""
    keep_freed_memory()  # before the pool forks, so the workers inherit it
    s = settings or Settings()
    t0 = time.perf_counter()
    stages: dict[str, float] = {}

    def mark(name: str, since: float) -> float:
        now = time.perf_counter()
        stages[name] = round(now - since, 3)
        return now

    if stage:
        stage("preconditions")
    cand = load_candidate(candidate_bytes)
    if s.mode == "sampled":
        raise NotImplementedError("sampled mode: use abfcert.check.sampled.check_sampled")
    p = compile_candidate(cand)
    grid = Grid.build(cand.domain.lo, cand.domain.hi, cand.grid.cells)
    pre = check_preconditions(p)
    t = mark("preconditions", t0)

    if stage:
        stage("cells")
    cells = run_cells(candidate_bytes, p, grid, s, progress)
    t = mark("cells", t)

    if stage:
        stage("separation")
    sep_unsafe = [
        check_box(p, grid, s, b, i, unsafe=True, status=cells.status)
        for i, b in enumerate(cand.unsafe)
    ]
    sep_init = [
        check_box(p, grid, s, b, i, unsafe=False, status=cells.status)
        for i, b in enumerate(cand.initial)
    ]
    t = mark("separation", t)

    gamma_fail = (0, np.empty(0, dtype=np.int64))
    if p.gamma is not None:
        if stage:
            stage("γ condition inside")
        from abfcert.check.cells import interior_failures

        gamma_fail = interior_failures(p, grid, s, cells.index[cells.status == INSIDE])
        t = mark("gamma", t)

    hidden_res = None
    if p.hidden:
        if stage:
            stage("hidden states")
        not_outside = np.nonzero(cells.status != OUTSIDE)[0]
        hidden_res = check_hidden(p, grid, s, cells.index[not_outside])
        t = mark("hidden", t)

    predicate = _assemble(
        cand,
        candidate_bytes,
        p,
        grid,
        s,
        pre,
        cells,
        sep_unsafe,
        sep_init,
        hidden_res,
        gamma_fail[0],
    )
    wall = time.perf_counter() - t0
    predicate = predicate.model_copy(
        update={"timings": cm.Timings(wall_seconds=round(wall, 3), stages=stages)}
    )
    statement: dict[str, object] = {
        "_type": cm.STATEMENT_TYPE,
        "subject": [{"name": cand.name, "digest": {"sha256": sha256_hex(candidate_bytes)}}],
        "predicateType": cm.PREDICATE_TYPE,
        "predicate": predicate.model_dump(mode="json"),
    }
    return CheckResult(statement, predicate, cells, p)


def _assemble(
    cand: Candidate,
    data: bytes,
    p: Problem,
    grid: Grid,
    s: Settings,
    pre: PreconditionReport,
    cells: ChunkResult,
    sep_unsafe: list[BoxResult],
    sep_init: list[BoxResult],
    hidden_res: HiddenResult | None,
    gamma_failures: int = 0,
) -> cm.Predicate:
    status = cells.status
    b_status = (
        status[np.searchsorted(cells.index, cells.b_index)]
        if cells.b_index.size
        else np.empty(0, np.uint8)
    )
    n = {k: int((status == k).sum()) for k in range(5)}
    boundary = n[CERTIFIED] + n[UNDECIDED] + n[VIOLATION]
    cz = int(((b_status == CERTIFIED) & cells.zero).sum())
    counts = cm.Counts(
        outside=n[OUTSIDE],
        inside=n[INSIDE],
        boundary=boundary,
        certified=n[CERTIFIED],
        certified_with_zero=cz,
        uncertified=n[UNDECIDED] + n[VIOLATION],
        undecided=n[UNDECIDED],
        violation=n[VIOLATION],
        proven_zero=int(cells.zero.sum()),
        searched=cells.searched,
    )
    eps = compute_epsilon(
        b_status, cells.zero, cells.orient, cells.area_total, cells.area_leak, grid.n_dims
    )
    epsilon = cm.Epsilon(
        cells=eps.cells,
        numerator=eps.numerator,
        denominator=eps.denominator,
        per_class=[
            cm.ClassEpsilon(
                axis=c.axis,
                dim=p.dims[c.axis],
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

    unc = (b_status == UNDECIDED) | (b_status == VIOLATION)
    regions = leaking_regions(
        cells.b_index[unc],
        grid.shape,
        cells.leak_lo[unc],
        cells.leak_hi[unc],
        cells.lie_lo[unc],
        b_status[unc] == VIOLATION,
    )
    witnesses = _witness_records(p, cells)
    by_cell = {w.cell: w for w in witnesses}
    region_records = [
        cm.LeakingRegion(
            id=i + 1,
            cells=int(r.cells.size),
            share_of_boundary=(r.cells.size / eps.denominator) if eps.denominator else 0.0,
            box=cm.Box(lo=[float(x) for x in r.box_lo], hi=[float(x) for x in r.box_hi]),
            worst_lie_lower=_f(r.worst),
            proven=r.proven,
            witness=by_cell.get(r.witness_cell) if r.witness_cell is not None else None,
        )
        for i, r in enumerate(regions[:MAX_REGIONS])
    ]

    # separation and samples
    def box_check(r: BoxResult) -> cm.BoxCheck:
        return cm.BoxCheck(
            index=r.index,
            cells=r.cells,
            proved=r.proved,
            failed_cells=r.failed_cells,
            worst_bound=_f(r.worst),
            worst_bound_hex=_hex(r.worst),
            failing_cells=list(r.failing),
        )

    samples = cand.samples
    safe_pts = _points(samples.safe_holdout, p.dims)
    unsafe_pts = _points(samples.unsafe, p.dims)
    total = grid.n_cells
    separation = cm.Separation(
        proved=all(r.proved for r in sep_unsafe + sep_init),
        unsafe=[box_check(r) for r in sep_unsafe],
        initial=[box_check(r) for r in sep_init],
        safe_holdout_inside=cm.SampleStats(
            count=int(safe_pts.shape[0]), share=sample_share(p, safe_pts, inside=True)
        ),
        unsafe_samples_outside=cm.SampleStats(
            count=int(unsafe_pts.shape[0]), share=sample_share(p, unsafe_pts, inside=False)
        ),
        volume_share_lower=n[INSIDE] / total,
        volume_share_upper=(n[INSIDE] + boundary) / total,
        volume_share_estimate=(n[INSIDE] + 0.5 * boundary) / total,
    )
    interior = int(np.prod([max(n - 2, 0) for n in grid.shape]))
    touching = total - interior  # cells with an index at 0 or n − 1 in some dimension
    enclosure = cm.Enclosure(
        rule="B_U < 0 proved on every cell touching the domain boundary",
        proved=cells.enclosure_failed.size == 0,
        cells_checked=touching,
        failed=int(cells.enclosure_failed.size),
        worst_upper=_f(float(cells.enclosure_worst.max())) if cells.enclosure_worst.size else None,
        failing_cells=[int(i) for i in cells.enclosure_failed[:100]],
    )

    hidden_rec, unproved = _hidden_record(cand, p, hidden_res)

    cc = pre.cross_check
    cross = cm.CrossCheck(
        performed=cc is not None,
        passed=None if cc is None else cc.passed,
        model=cand.system.model,
        reason=pre.cross_check_reason,
        items=[] if cc is None else [cm.CrossCheckItem(**c.to_dict()) for c in cc.checks],
    )
    preconditions = cm.Preconditions(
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

    failures = []
    if not separation.proved:
        failures.append("separation not proved")
    if not enclosure.proved:
        failures.append(
            f"enclosure failed on {enclosure.failed} cells touching the domain boundary"
        )
    if cc is not None and not cc.passed:
        failures.append("the symbolic cross-check of the embedded equations failed")
    if gamma_failures:
        failures.append(f"L_f B + γB > τ not proved on {gamma_failures} cells inside {{B ≥ 0}}")
    verdict = decide(
        sampled=s.mode == "sampled",
        unproved_assumptions=unproved,
        failures=failures,
        epsilon=eps.verdict_value,
        epsilon_max=s.epsilon_max,
        require=s.require,
    )
    text, symbols, assumptions, estimated = claim_sentence(
        disturbances=[(w.name, w.lo, w.hi) for w in cand.system.disturbances],
        hidden=list(p.hidden),
        hidden_proved=None if hidden_res is None else hidden_res.proved,
        tau=s.tau,
        loop=cand.loop.kind,
        condition=cand.condition.kind,
        gamma=cand.condition.gamma,
        sampled=s.mode == "sampled",
        certified=counts.certified,
        cross_checked=None if cc is None else cc.passed,
    )
    claim = cm.Claim(
        text=text,
        symbols=symbols,
        equations=dict(cand.system.equations),
        parameters=dict(cand.system.parameters),
        loop=cand.loop.kind,
        assumptions=assumptions,
        estimated=estimated,
    )
    claims = _compare_claims(cand, eps.verdict_value, verdict.klass)

    zero_cells = cells.b_index[cells.zero]
    zero_pairs = cells.zero_pair[cells.zero]
    pick = (
        np.unique(
            np.linspace(0, zero_cells.size - 1, min(MAX_ZERO_SAMPLE, zero_cells.size)).astype(
                np.int64
            )
        )
        if zero_cells.size
        else np.empty(0, np.int64)
    )
    decisions = _decisions(status)
    digests = cm.Digests(
        decisions_sha256=decisions.sha256,
        boundary_sha256=_digest(cells.b_index, cells.zero_pair, b_status),
        bounds_sha256=_digest(cells.b_lo, cells.b_hi, cells.lie_lo),
    )
    env = environment()
    return cm.Predicate(
        issued_at=datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        candidate=cm.CandidateRef(
            name=cand.name, sha256=sha256_hex(data), schema_version=cand.schema_version
        ),
        checker=cm.CheckerInfo(
            version=env["abfcert"],
            dependencies=dependency_versions(),
            environment=env,
            fingerprint=fingerprint(env),
        ),
        settings=cm.SettingsRecord(
            mode=s.mode,
            depth=s.depth,
            tau=s.tau,
            tau_hex=float(s.tau).hex(),
            epsilon_max=s.epsilon_max,
            epsilon_max_source=s.epsilon_max_source,
            require=list(s.require),
            witness_depth=s.witness_depth,
            max_leaves_per_cell=s.max_leaves_per_cell,
            tight=s.tight,
            near_boundary_only=s.near_boundary_only,
            rounding=ROUNDING,
            batch_rows=BATCH_ROWS,
        ),
        grid=cm.GridRecord(
            dims=list(p.dims),
            cells=list(cand.grid.cells),
            total=total,
            lo=list(cand.domain.lo),
            hi=list(cand.domain.hi),
            leaves_examined=int(cells.leaves.sum()),
            refined_cells=int((cells.leaves > 1).sum()),
        ),
        counts=counts,
        epsilon=epsilon,
        lie_histogram=_histogram(cells.lie_lo),
        leaking_regions=region_records,
        regions_total=len(regions),
        witnesses=witnesses,
        separation=separation,
        enclosure=enclosure,
        condition=cm.ConditionRecord(
            kind=cand.condition.kind,
            gamma=cand.condition.gamma,
            interior_cells=n[INSIDE] if p.gamma is not None else 0,
            interior_failures=gamma_failures,
        ),
        hidden=hidden_rec,
        cross_check=cross,
        preconditions=preconditions,
        verdict=cm.Verdict(
            evidence=verdict.evidence,
            klass=verdict.klass,
            epsilon=verdict.epsilon,
            epsilon_max=s.epsilon_max,
            epsilon_max_source=s.epsilon_max_source,
            require=list(s.require),
            meets_requirement=verdict.meets,
            reasons=verdict.reasons,
        ),
        claim=claim,
        candidate_claims=claims,
        decisions=decisions,
        zero_points_sample=[
            cm.ZeroPoint(cell=int(zero_cells[i]), pair=int(zero_pairs[i])) for i in pick
        ],
        digests=digests,
        timings=cm.Timings(wall_seconds=0.0, stages={}),
    )


def _points(ps, dims: tuple[str, ...]) -> F64:  # type: ignore[no-untyped-def]
    if ps is None or not ps.points:
        return np.empty((0, len(dims)))
    arr = np.array(ps.points, dtype=np.float64)
    missing = [d for d in dims if d not in ps.dims]
    if missing:
        return np.empty((0, len(dims)))
    return arr[:, [ps.dims.index(d) for d in dims]]


def _hidden_record(cand: Candidate, p: Problem, res) -> tuple[cm.Hidden, list[str]]:  # type: ignore[no-untyped-def]
    if not p.hidden:
        return cm.Hidden(
            applies=False,
            proved=None,
            dims=[],
            box=None,
            faces_checked=0,
            failed=0,
            recorded_outside_share=None,
            assumption=None,
        ), []
    assert cand.hidden is not None
    fs = cand.samples.full_states
    share = None
    if fs is not None and fs.points and all(h in fs.dims for h in p.hidden):
        share = recorded_outside_share(p, np.array(fs.points), list(fs.dims), None)
    assumption = None
    unproved = []
    if not res.proved:
        seen = (
            "no recorded full states to compare"
            if share is None
            else f"{100 * share:.2f} % of recorded states lie outside H"
        )
        assumption = f"assumes the hidden states stay in H (not proved; {seen})"
        unproved.append(assumption)
    box = cm.Box(lo=list(cand.hidden.lo), hi=list(cand.hidden.hi))
    return (
        cm.Hidden(
            applies=True,
            proved=res.proved,
            dims=list(cand.hidden.dims),
            box=box,
            faces_checked=res.faces_checked,
            failed=res.failed,
            recorded_outside_share=share,
            assumption=assumption,
        ),
        unproved,
    )


def _compare_claims(cand: Candidate, eps: float | None, klass: str) -> list[cm.ClaimComparison]:
    out = []
    c = cand.claims
    if c.epsilon is not None:
        out.append(
            cm.ClaimComparison(
                name="epsilon",
                claimed=c.epsilon,
                derived=eps,
                agrees=None if eps is None else abs(c.epsilon - eps) <= 1e-9 + 1e-6 * abs(eps),
            )
        )
    if c.certified_percent is not None:
        d = None if eps is None else 100.0 * (1.0 - eps)
        out.append(
            cm.ClaimComparison(
                name="certified_percent",
                claimed=c.certified_percent,
                derived=d,
                agrees=None if d is None else abs(c.certified_percent - d) <= 1e-6,
            )
        )
    if c.verdict is not None:
        out.append(
            cm.ClaimComparison(
                name="verdict", claimed=c.verdict, derived=klass, agrees=c.verdict == klass
            )
        )
    return out


def uncertified_points(result: CheckResult) -> F64:
    """Counterexample states for the learner: the centre of every uncertified cell's leak hull
    and every witness point (over the domain dimensions)."""
    c = result.cells
    b_status = (
        c.status[np.searchsorted(c.index, c.b_index)] if c.b_index.size else np.empty(0, np.uint8)
    )
    unc = (b_status == UNDECIDED) | (b_status == VIOLATION)
    centres = 0.5 * c.leak_lo[unc] + 0.5 * c.leak_hi[unc]
    if c.witnesses is not None and c.witnesses.proved.size:
        pts = c.witnesses.fixed[:, list(result.problem.dim_columns)]
        centres = np.concatenate([centres, pts])
    return np.asarray(centres[np.isfinite(centres).all(axis=1)], dtype=np.float64)


__all__ = ["CheckResult", "check_candidate", "decode_decisions", "run_cells", "uncertified_points"]
