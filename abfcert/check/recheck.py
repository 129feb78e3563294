"""``verify --recheck``: re-run a certificate's check with its recorded settings and compare.

The re-run does not search for witnesses: it re-proves the recorded ones (the same three
interval facts, in their recorded cells), then compares the per-cell decisions and ε,
re-proves the recorded zero points, compares the hex bounds when the environment fingerprint
matches, and compares the verdict. A sampled-mode certificate is re-estimated from the same
transitions (their digest must match the certificate's).
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence

import numpy as np

from abfcert.check.bounds import point_value_bounds
from abfcert.check.environment import environment, fingerprint
from abfcert.check.findings import Finding
from abfcert.check.grid import Grid
from abfcert.check.pool import Progress
from abfcert.check.problem import Problem
from abfcert.check.run import CheckResult, check_candidate
from abfcert.check.settings import Settings
from abfcert.check.status import UNDECIDED, VIOLATION
from abfcert.check.witness import verify_witness
from abfcert.check.zeros import PAIR_BASE, probe_point
from abfcert.errors import InputError
from abfcert.interval.quiet import quietly
from abfcert.schema import certificate as cm
from abfcert.schema import sha256_hex


def recorded_settings(
    st: cm.SettingsRecord, workers: int, witnesses: Sequence[cm.Witness] = ()
) -> Settings:
    """The settings a certificate records, with the search off: the recorded witnesses stop
    their cells' refinement where they were found, and are re-proved separately."""
    return Settings(
        mode=st.mode,
        depth=st.depth,
        tau=st.tau,
        epsilon_max=st.epsilon_max,
        epsilon_max_source=st.epsilon_max_source,
        require=(st.require[0], st.require[1]),
        witness_depth=st.witness_depth,
        max_leaves_per_cell=st.max_leaves_per_cell,
        witness_leaves=st.witness_leaves,
        max_leaves_total=st.max_leaves_total,
        side_leaves_per_cell=st.side_leaves_per_cell,
        tight=st.tight,
        split=st.split,
        lie_bound=st.lie_bound,
        monotone_controls=st.monotone_controls,
        split_disturbances=st.split_disturbances,
        near_boundary_only=st.near_boundary_only,
        search=False,
        stop_at=tuple((w.cell, w.level) for w in witnesses),
        workers=workers,
    )


def _grid(p: Problem) -> Grid:
    c = p.candidate
    return Grid.build(c.domain.lo, c.domain.hi, c.grid.cells)


def _hex_rows(rows: list[list[str]]) -> np.ndarray:
    return np.array([[float.fromhex(x) for x in r] for r in rows])


def reprove_witnesses(
    p: Problem, witnesses: list[cm.Witness], status: np.ndarray
) -> tuple[Finding, np.ndarray]:
    """Re-prove each recorded witness inside its recorded (undecided) cell; returns the finding
    and the cells re-proved."""
    blo = _hex_rows([w.box_hex[0] for w in witnesses])
    bhi = _hex_rows([w.box_hex[1] for w in witnesses])
    pm = _hex_rows([w.p_minus_hex for w in witnesses])
    pp = _hex_rows([w.p_plus_hex for w in witnesses])
    fixed = np.tile(p.var_lo, (len(witnesses), 1))
    for k, w in enumerate(witnesses):
        for name, val in w.fixed.items():
            fixed[k, p.variables.index(name)] = val
    good = verify_witness(p, blo, bhi, pm, pp, fixed)
    cells = np.array([w.cell for w in witnesses])
    clo, chi = _grid(p).boxes(cells)
    within = (clo <= blo).all(1) & (bhi <= chi).all(1)
    ok = good & within & (status[cells] == UNDECIDED)
    detail = f"{int(ok.sum())} of {len(witnesses)} re-proved in their cells"
    return Finding("recheck: witnesses", bool(ok.all()), detail), cells[ok]


def reprove_zero_points(p: Problem, zs: list[cm.ZeroPoint]) -> Finding:
    """Each recorded zero point: its two probe points still have provably opposite signs."""
    lo, hi = _grid(p).boxes(np.array([z.cell for z in zs]))

    def probes(which: list[int]) -> np.ndarray:
        return np.stack(
            [probe_point(lo[i : i + 1], hi[i : i + 1], which[i])[0] for i in range(len(zs))]
        )

    _, vn_hi = point_value_bounds(p, probes([z.pair // PAIR_BASE for z in zs]))
    vp_lo, _ = point_value_bounds(p, probes([z.pair % PAIR_BASE for z in zs]))
    ok = (vn_hi < 0) & (vp_lo > 0)
    return Finding(
        "recheck: zero points", bool(ok.all()), f"{int(ok.sum())} of {len(zs)} re-proved"
    )


def _rerun(
    pred: cm.Predicate,
    candidate_bytes: bytes,
    s: Settings,
    transitions: bytes | None,
    progress: Progress | None,
) -> CheckResult | Finding:
    if pred.settings.mode != "sampled":
        return check_candidate(candidate_bytes, s, progress=progress)
    if transitions is None:
        raise InputError("--recheck of a sampled-mode certificate needs its --transitions")
    from abfcert.check.sampled import check_sampled

    recorded = pred.sampled.transitions_sha256 if pred.sampled else None
    if sha256_hex(transitions) != recorded:
        return Finding(
            "recheck: transitions", False, "the transitions' sha256 differs from the certificate's"
        )
    return check_sampled(candidate_bytes, transitions, s)


def _decision_findings(pred: cm.Predicate, rp: cm.Predicate, status: np.ndarray) -> list[Finding]:
    dig = hashlib.sha256(status.astype(np.uint8).tobytes()).hexdigest()
    same = dig == pred.digests.decisions_sha256
    n_unc = int(((status == UNDECIDED) | (status == VIOLATION)).sum())
    e, re_ = pred.epsilon, rp.epsilon
    return [
        Finding(
            "recheck: decisions",
            same,
            "per-cell decisions identical" if same else "per-cell decisions differ",
        ),
        Finding(
            "recheck: epsilon",
            n_unc == e.numerator and re_.denominator == e.denominator,
            f"{n_unc}/{re_.denominator} vs {e.numerator}/{e.denominator}",
        ),
    ]


def _bounds_finding(pred: cm.Predicate, rp: cm.Predicate) -> Finding:
    if fingerprint(environment()) != pred.checker.fingerprint:
        return Finding(
            "recheck: hex bounds", True, "skipped: another environment (decisions compared instead)"
        )
    return Finding(
        "recheck: hex bounds",
        rp.digests.bounds_sha256 == pred.digests.bounds_sha256,
        "bounds bit-identical (same environment)",
    )


@quietly
def recheck(
    pred: cm.Predicate,
    candidate_bytes: bytes,
    *,
    workers: int = 1,
    transitions: bytes | None = None,
    progress: Progress | None = None,
) -> list[Finding]:
    """Re-run and compare (see the module doc); ``progress(done, total)`` as cells are
    re-checked."""
    st = pred.settings
    if float(st.tau).hex() != st.tau_hex:
        return [Finding("recheck: settings", False, "tau and tau_hex disagree")]
    s = recorded_settings(st, workers, pred.witnesses)
    res = _rerun(pred, candidate_bytes, s, transitions, progress)
    if isinstance(res, Finding):
        return [res]
    out: list[Finding] = []
    status = res.cells.status.copy()
    if pred.witnesses:
        found, proved = reprove_witnesses(res.problem, pred.witnesses, status)
        out.append(found)
        status[proved] = VIOLATION
    rp = res.predicate
    out += _decision_findings(pred, rp, status)
    if pred.zero_points_sample:
        out.append(reprove_zero_points(res.problem, pred.zero_points_sample))
    out.append(_bounds_finding(pred, rp))
    out.append(
        Finding(
            "recheck: verdict",
            (rp.verdict.evidence, rp.verdict.klass) == (pred.verdict.evidence, pred.verdict.klass),
            f"{rp.verdict.evidence} {rp.verdict.klass}",
        )
    )
    return out
