"""The certificate payload: an in-toto statement whose predicate gathers the sections of one
check (:mod:`~abfcert.check.sections`), the verdict and claim, and the records a reviewer
needs to reproduce it (settings, grid, checker, decisions, digests, zero points)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from datetime import UTC, datetime

import numpy as np

from abfcert.check import sections
from abfcert.check.cells import ChunkResult
from abfcert.check.claim import claim_sentence, compare_claims
from abfcert.check.decisions import digest, encode_decisions
from abfcert.check.environment import dependency_versions, environment, fingerprint
from abfcert.check.epsilon import compute_epsilon
from abfcert.check.grid import Grid
from abfcert.check.hidden import HiddenResult
from abfcert.check.preconditions import PreconditionReport
from abfcert.check.problem import Problem
from abfcert.check.separation import BoxResult
from abfcert.check.settings import Settings
from abfcert.check.verdict import Findings, VerdictResult, decide, failures, summary
from abfcert.errors import InputError
from abfcert.interval.batching import BATCH_ROWS
from abfcert.interval.rounding import F64
from abfcert.schema import certificate as cm
from abfcert.schema import sha256_hex
from abfcert.schema.candidate import Candidate

ROUNDING = (
    "float64 round-to-nearest with a-priori outward error bounds (midpoint-radius products, "
    "γ_n terms; 2^-44 relative slack on library transcendentals)"
)
MAX_ZERO_SAMPLE = 2000
HIST_BINS = 40


@dataclass(frozen=True)
class Outcome:
    """Everything one check computed, before it is written down."""

    candidate: Candidate
    data: bytes  # the candidate's exact bytes
    problem: Problem
    grid: Grid
    settings: Settings
    preconditions: PreconditionReport
    cells: ChunkResult
    unsafe: list[BoxResult]
    initial: list[BoxResult]
    hidden: HiddenResult | None
    gamma_failures: int = 0


def histogram(values: F64) -> cm.Histogram:
    v = values[np.isfinite(values)]
    if v.size == 0:
        return cm.Histogram(edges=[], counts=[], below=0, above=0)
    lo, hi = float(v.min()), float(v.max())
    pad = 1e-6 * max(1.0, abs(lo), abs(hi))
    if hi - lo < pad:
        lo, hi = lo - pad, hi + pad
    if np.isfinite(hi - lo):
        counts, edges = np.histogram(v, bins=HIST_BINS, range=(lo, hi))
    else:  # the range itself overflows: edges as convex combinations of the ends
        t = np.linspace(0.0, 1.0, HIST_BINS + 1)
        edges = np.unique(lo * (1.0 - t) + hi * t)
        counts, edges = np.histogram(v, bins=edges)
    return cm.Histogram(
        edges=[float(e) for e in edges], counts=[int(c) for c in counts], below=0, above=0
    )


def zero_points(cells: ChunkResult) -> list[cm.ZeroPoint]:
    """An evenly spaced sample of the proven zeros (re-proved by ``verify --recheck``)."""
    zero_cells = cells.b_index[cells.zero]
    zero_pairs = cells.zero_pair[cells.zero]
    if not zero_cells.size:
        return []
    n = min(MAX_ZERO_SAMPLE, zero_cells.size)
    pick = np.unique(np.linspace(0, zero_cells.size - 1, n).astype(np.int64))
    return [cm.ZeroPoint(cell=int(zero_cells[i]), pair=int(zero_pairs[i])) for i in pick]


def _source_date_epoch() -> int | None:
    epoch = os.environ.get("SOURCE_DATE_EPOCH", "").strip()
    if not epoch:
        return None
    if not epoch.isdigit():
        raise InputError(f"SOURCE_DATE_EPOCH must be a number of seconds, got {epoch!r}")
    return int(epoch)


def issued_at() -> str:
    """Now, or ``SOURCE_DATE_EPOCH`` when set (reproducible builds)."""
    epoch = _source_date_epoch()
    when = datetime.now(UTC) if epoch is None else datetime.fromtimestamp(epoch, UTC)
    return when.strftime("%Y-%m-%dT%H:%M:%SZ")


def recorded_timings(measured: cm.Timings) -> cm.Timings:
    """The measured timings, or none under ``SOURCE_DATE_EPOCH`` (with it the certificate of
    the same candidate and settings is byte-identical from run to run)."""
    if _source_date_epoch() is None:
        return measured
    return cm.Timings(wall_seconds=0.0, stages={})


def settings_record(s: Settings) -> cm.SettingsRecord:
    return cm.SettingsRecord(
        mode=s.mode,
        depth=s.depth,
        tau=s.tau,
        tau_hex=float(s.tau).hex(),
        epsilon_max=s.epsilon_max,
        epsilon_max_source=s.epsilon_max_source,
        require=list(s.require),
        witness_depth=s.witness_depth,
        max_leaves_per_cell=s.max_leaves_per_cell,
        witness_leaves=s.witness_leaves,
        max_leaves_total=s.max_leaves_total,
        side_leaves_per_cell=s.side_leaves_per_cell,
        tight=s.tight,
        split=s.split,
        lie_bound=s.lie_bound,
        monotone_controls=s.monotone_controls,
        split_disturbances=s.split_disturbances,
        near_boundary_only=s.near_boundary_only,
        rounding=ROUNDING,
        batch_rows=BATCH_ROWS,
    )


def checker_info() -> cm.CheckerInfo:
    env = environment()
    return cm.CheckerInfo(
        version=env["abfcert"],
        dependencies=dependency_versions(),
        environment=env,
        fingerprint=fingerprint(env),
    )


def grid_record(o: Outcome) -> cm.GridRecord:
    cand, cells = o.candidate, o.cells
    return cm.GridRecord(
        dims=list(o.problem.dims),
        cells=list(cand.grid.cells),
        total=o.grid.n_cells,
        lo=list(cand.domain.lo),
        hi=list(cand.domain.hi),
        leaves_examined=int(cells.leaves.sum()),
        refined_cells=int((cells.leaves > 1).sum()),
    )


def predicate(o: Outcome) -> cm.Predicate:
    """The predicate of one check (timings are filled in by the caller)."""
    cand, p, s, cells = o.candidate, o.problem, o.settings, o.cells
    b_status = sections.boundary_status(cells)
    counts = sections.counts(cells, b_status)
    eps = compute_epsilon(
        b_status, cells.zero, cells.orient, cells.area_total, cells.area_leak, o.grid.n_dims
    )
    witnesses = sections.witnesses(p, cells)
    regions, regions_total = sections.regions(cells, b_status, o.grid, eps.denominator, witnesses)
    separation = sections.separation(cand, p, counts, o.grid.n_cells, o.unsafe, o.initial)
    enclosure = sections.enclosure(cells, o.grid)
    hidden, unproved = sections.hidden(cand, p, o.hidden, sampled=s.mode == "sampled")
    cross = sections.cross_check(cand, o.preconditions)
    decisions = encode_decisions(cells.status)
    verdict = decide(
        sampled=s.mode == "sampled",
        unproved_assumptions=unproved,
        failures=failures(
            separation_proved=separation.proved,
            enclosure_failed=enclosure.failed,
            cross_check_passed=cross.passed if cross.performed else None,
            gamma_failures=o.gamma_failures,
        ),
        epsilon=eps.verdict_value,
        epsilon_max=s.epsilon_max,
        require=s.require,
    )
    findings = _findings(counts, separation, enclosure, cross, o.gamma_failures)
    return cm.Predicate(
        issued_at=issued_at(),
        candidate=cm.CandidateRef(
            name=cand.name, sha256=sha256_hex(o.data), schema_version=cand.schema_version
        ),
        checker=checker_info(),
        settings=settings_record(s),
        grid=grid_record(o),
        counts=counts,
        epsilon=sections.epsilon(eps, p.dims),
        lie_histogram=histogram(cells.lie_lo),
        leaking_regions=regions,
        regions_total=regions_total,
        witnesses=witnesses,
        separation=separation,
        enclosure=enclosure,
        condition=cm.ConditionRecord(
            kind=cand.condition.kind,
            gamma=cand.condition.gamma,
            interior_cells=counts.inside if p.gamma is not None else 0,
            interior_failures=o.gamma_failures,
        ),
        hidden=hidden,
        cross_check=cross,
        preconditions=sections.preconditions(o.preconditions),
        verdict=verdict_record(verdict, s, findings),
        claim=claim(o, hidden.proved, counts.certified, cross),
        candidate_claims=compare_claims(cand, eps.verdict_value, verdict.klass),
        decisions=decisions,
        zero_points_sample=zero_points(cells),
        digests=cm.Digests(
            decisions_sha256=decisions.sha256,
            boundary_sha256=digest(cells.b_index, cells.zero_pair, b_status),
            bounds_sha256=digest(cells.b_lo, cells.b_hi, cells.lie_lo),
        ),
        refinement=sections.refinement(cells, s) if s.mode == "interval" else None,
        timings=cm.Timings(wall_seconds=0.0, stages={}),
    )


def _findings(
    counts: cm.Counts,
    separation: cm.Separation,
    enclosure: cm.Enclosure,
    cross: cm.CrossCheck,
    gamma_failures: int,
) -> Findings:
    """What the check established against the candidate (for the verdict's wording)."""
    return Findings(
        violations=counts.violation,
        enclosure_failed=enclosure.failed,
        enclosure_proven=enclosure.proven_failures,
        separation_failed=[
            (f"{kind} box {b.index}", b.failed_cells, b.proven_failures)
            for kind, boxes in (("unsafe", separation.unsafe), ("initial", separation.initial))
            for b in boxes
            if not b.proved
        ],
        cross_check_failed=cross.performed and cross.passed is False,
        gamma_failures=gamma_failures,
    )


def verdict_record(verdict: VerdictResult, s: Settings, findings: Findings) -> cm.Verdict:
    rejection, proven, line = summary(verdict, s.epsilon_max, findings)
    return cm.Verdict(
        evidence=verdict.evidence,
        klass=verdict.klass,
        epsilon=verdict.epsilon,
        epsilon_max=s.epsilon_max,
        epsilon_max_source=s.epsilon_max_source,
        require=list(s.require),
        meets_requirement=verdict.meets,
        reasons=verdict.reasons,
        rejection=rejection,
        proven=proven,
        summary=line,
    )


def claim(o: Outcome, hidden_proved: bool | None, certified: int, cross: cm.CrossCheck) -> cm.Claim:
    cand, s = o.candidate, o.settings
    text, symbols, assumptions, estimated = claim_sentence(
        disturbances=[(w.name, w.lo, w.hi) for w in cand.system.disturbances],
        hidden=list(o.problem.hidden),
        hidden_proved=hidden_proved,
        tau=s.tau,
        loop=cand.loop.kind,
        condition=cand.condition.kind,
        gamma=cand.condition.gamma,
        sampled=s.mode == "sampled",
        certified=certified,
        cross_checked=cross.passed if cross.performed else None,
        dt=cand.loop.dt,
        precision=getattr(cand.controller, "precision", None),
        external=cand.controller.name if cand.controller.kind == "external" else None,
    )
    return cm.Claim(
        text=text,
        symbols=symbols,
        equations=dict(cand.system.equations),
        parameters=dict(cand.system.parameters),
        loop=cand.loop.kind,
        assumptions=assumptions,
        estimated=estimated,
    )


def statement(cand: Candidate, data: bytes, pred: cm.Predicate) -> dict[str, object]:
    """The in-toto statement around a predicate."""
    return {
        "_type": cm.STATEMENT_TYPE,
        "subject": [{"name": cand.name, "digest": {"sha256": sha256_hex(data)}}],
        "predicateType": cm.PREDICATE_TYPE,
        "predicate": pred.model_dump(mode="json"),
    }


__all__ = ["Outcome", "predicate", "statement"]
