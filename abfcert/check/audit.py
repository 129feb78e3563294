"""The internal arithmetic of a certificate, without re-running anything: the counts add up,
ε recomputes from its terms and classes, the per-cell decisions decode to the counts and the
digest, and the verdict follows from the recorded results."""

from __future__ import annotations

import hashlib

from abfcert.check.decisions import decode_decisions
from abfcert.check.findings import Finding
from abfcert.schema import certificate as cm


def _counts(pred: cm.Predicate) -> list[Finding]:
    c, total = pred.counts, pred.grid.total
    return [
        Finding(
            "counts: cells",
            c.outside + c.inside + c.boundary == total,
            f"{c.outside} + {c.inside} + {c.boundary} vs {total}",
        ),
        Finding(
            "counts: boundary",
            c.certified + c.uncertified == c.boundary,
            f"{c.certified} + {c.uncertified} vs {c.boundary}",
        ),
        Finding(
            "counts: uncertified",
            c.undecided + c.violation == c.uncertified,
            f"{c.undecided} + {c.violation} vs {c.uncertified}",
        ),
    ]


def _epsilon(pred: cm.Predicate) -> list[Finding]:
    c, e = pred.counts, pred.epsilon
    ok_num = e.numerator == c.uncertified and e.denominator == c.uncertified + c.certified_with_zero
    eps = e.numerator / e.denominator if e.denominator else None
    cls_ok = (
        sum(k.uncertified for k in e.per_class) == e.numerator
        and sum(k.denominator for k in e.per_class) == e.denominator
    )
    vals = [k.epsilon for k in e.per_class if k.epsilon is not None]
    vmax = max(vals) if vals else eps
    return [
        Finding("epsilon: terms", ok_num, f"{e.numerator}/{e.denominator}"),
        Finding("epsilon: value", eps == e.cells, f"{e.cells} vs {eps}"),
        Finding("epsilon: classes", cls_ok and vmax == e.verdict_value, f"max class {vmax}"),
    ]


def _decisions(pred: cm.Predicate) -> Finding:
    c, total = pred.counts, pred.grid.total
    try:
        codes = decode_decisions(pred.decisions, total)
    except Exception as exc:  # any decoding failure is a finding, not a crash
        return Finding("decisions", False, f"cannot decode: {exc}")
    dig = hashlib.sha256(codes.tobytes()).hexdigest()
    counted = [int((codes == k).sum()) for k in range(5)]
    ok = (
        codes.size == total
        and dig == pred.decisions.sha256 == pred.digests.decisions_sha256
        and counted == [c.outside, c.inside, c.certified, c.undecided, c.violation]
    )
    return Finding("decisions", ok, "per-cell codes match the counts and digest")


def expected_class(pred: cm.Predicate) -> str:
    """The verdict class the recorded results imply."""
    v = pred.verdict
    failing = (
        (not pred.separation.proved)
        or (not pred.enclosure.proved)
        or (pred.cross_check.performed and pred.cross_check.passed is False)
        or pred.condition.interior_failures > 0
    )
    if failing or v.epsilon is None:
        return "rejected"
    if v.epsilon == 0:
        return "barrier"
    return "almost-barrier" if v.epsilon <= v.epsilon_max else "rejected"


def _verdict(pred: cm.Predicate) -> list[Finding]:
    v, expected = pred.verdict, expected_class(pred)
    out = [
        Finding(
            "verdict",
            v.klass == expected and v.epsilon == pred.epsilon.verdict_value,
            f"{v.evidence} {v.klass} (expected class {expected})",
        )
    ]
    if pred.settings.mode == "sampled":
        out.append(
            Finding("evidence", v.evidence == "estimated", "sampled mode must be 'estimated'")
        )
    return out


def arithmetic(pred: cm.Predicate) -> list[Finding]:
    """Internal consistency: counts add up, ε recomputes, decisions match, verdict follows."""
    return [*_counts(pred), *_epsilon(pred), _decisions(pred), *_verdict(pred)]
