"""The verdict banner: the evidence word, the class, the claim — never more than the certificate.

The evidence word is exactly the certificate's ``verdict.evidence``: ``proved``, ``conditional``
(with every unproved assumption named) or ``estimated`` (sampled mode). A certificate whose
verdict claims more than its own records support (a sampled check that says ``proved``, a
``proved`` verdict over hidden states that were not proved to stay in H, a class that its ε,
separation or enclosure contradict) is refused rather than rendered.
"""

from __future__ import annotations

from dataclasses import dataclass

from abfcert.errors import InputError
from abfcert.report.fmt import num
from abfcert.schema.certificate import Predicate

ASSUMED_PREFIX = "assumed, not proved: "
HIDDEN_DEFAULT = "assumes the hidden states stay in H (not proved)"

EVIDENCE_NOTES = {
    "proved": (
        "interval arithmetic with outward rounding; every assumption the verdict depends on "
        "was proved"
    ),
    "conditional": "interval arithmetic, resting on an assumption that was not proved",
    "estimated": (
        "sampled mode: Lie derivatives come from finite differences of recorded transitions; "
        "these are estimates, not proofs"
    ),
}


@dataclass(frozen=True)
class Headline:
    evidence: str
    klass: str
    evidence_note: str
    assumptions: tuple[str, ...]
    verdict_line: str
    claim: str
    symbols: str
    meets: bool
    require: str
    sampled: bool
    rejection: str | None = None  # rejected: "proven" (something was proved wrong) or "not proven"
    summary: str = ""
    proven: tuple[str, ...] = ()


def unproved_assumptions(pred: Predicate) -> tuple[str, ...]:
    """Every assumption the verdict names as not proved, without duplicates, in order."""
    names: list[str] = []
    if pred.hidden.applies and pred.hidden.proved is not True:
        names.append(pred.hidden.assumption or HIDDEN_DEFAULT)
    for r in pred.verdict.reasons:
        if r.startswith(ASSUMED_PREFIX):
            names.append(r.removeprefix(ASSUMED_PREFIX))
    return tuple(dict.fromkeys(names))


def overclaim(pred: Predicate) -> str | None:
    """Why the verdict claims more than the certificate's own records, or ``None``."""
    v = pred.verdict
    if pred.settings.mode == "sampled" and v.evidence != "estimated":
        return f"a sampled-mode check with evidence {v.evidence!r} (must be 'estimated')"
    if v.evidence == "proved" and unproved_assumptions(pred):
        return "evidence 'proved' although the verdict names an assumption that was not proved"
    if v.evidence == "conditional" and not unproved_assumptions(pred):
        return "evidence 'conditional' without naming the unproved assumption"
    if v.klass != "rejected":
        if v.epsilon is None:
            return f"class {v.klass!r} without an ε"
        if v.klass == "barrier" and v.epsilon != 0.0:
            return f"class 'barrier' with ε = {v.epsilon!r}"
        if v.epsilon > v.epsilon_max:
            return f"class {v.klass!r} with ε = {v.epsilon!r} above ε_max = {v.epsilon_max!r}"
        if not pred.separation.proved:
            return f"class {v.klass!r} although separation was not established"
        if not pred.enclosure.proved:
            return f"class {v.klass!r} although enclosure was not established"
        if pred.condition.kind == "gamma" and pred.condition.interior_failures:
            return f"class {v.klass!r} although the γ condition failed inside {{B ≥ 0}}"
    return None


def _verdict_line(pred: Predicate) -> str:
    v = pred.verdict
    if v.summary:
        return f"{v.summary} (ε_max source: {v.epsilon_max_source})"
    source = f"ε_max = {num(v.epsilon_max)} (source: {v.epsilon_max_source})"
    if v.klass == "barrier":
        return f"barrier: ε = 0, every boundary cell with a zero is certified; {source}"
    if v.klass == "almost-barrier":
        return f"almost-barrier: ε = {num(v.epsilon)} ≤ {source}"
    reasons = [r for r in v.reasons if not r.startswith(ASSUMED_PREFIX)]
    if any("ε_max" in r for r in reasons):
        return "rejected: " + "; ".join(reasons) + f" (ε_max source: {v.epsilon_max_source})"
    return "rejected: " + "; ".join([*reasons, f"ε = {num(v.epsilon)}, {source}"])


def headline(pred: Predicate) -> Headline:
    """The banner for ``pred``; :class:`InputError` when the verdict over-claims."""
    problem = overclaim(pred)
    if problem is not None:
        raise InputError(f"certificate is inconsistent: {problem}; refusing to render a report")
    v = pred.verdict
    assumptions = unproved_assumptions(pred)
    return Headline(
        evidence=v.evidence,
        klass=v.klass,
        evidence_note=EVIDENCE_NOTES[v.evidence],
        assumptions=assumptions,
        verdict_line=_verdict_line(pred),
        claim=pred.claim.text,
        symbols=pred.claim.symbols,
        meets=v.meets_requirement,
        require=" ".join(v.require),
        sampled=pred.settings.mode == "sampled",
        rejection=v.rejection,
        summary=v.summary,
        proven=tuple(v.proven),
    )
