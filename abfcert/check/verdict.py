"""Verdicts (evidence × class).

Evidence: ``proved`` (interval mode, every assumption proved), ``conditional`` (interval mode,
an assumption such as H not proved — named), ``estimated`` (sampled mode). Class: ``barrier``
(ε = 0), ``almost-barrier`` (ε ≤ ε_max), ``rejected`` (separation, enclosure or the
cross-check fails, or ε > ε_max). ε_max is the checker's setting, never the candidate's.
"""

from __future__ import annotations

from dataclasses import dataclass

from abfcert.check.settings import CLASS_ORDER, EVIDENCE_ORDER


def failures(
    *,
    separation_proved: bool,
    enclosure_failed: int,
    cross_check_passed: bool | None,
    gamma_failures: int,
) -> list[str]:
    """The reasons that reject a candidate whatever its ε."""
    out = []
    if not separation_proved:
        out.append("separation not proved")
    if enclosure_failed:
        out.append(f"enclosure failed on {enclosure_failed} cells touching the domain boundary")
    if cross_check_passed is False:
        out.append("the symbolic cross-check of the embedded equations failed")
    if gamma_failures:
        out.append(f"L_f B + γB > τ not proved on {gamma_failures} cells inside {{B ≥ 0}}")
    return out


@dataclass(frozen=True)
class VerdictResult:
    evidence: str
    klass: str
    epsilon: float | None
    meets: bool
    reasons: list[str]


def decide(
    *,
    sampled: bool,
    unproved_assumptions: list[str],
    failures: list[str],
    epsilon: float | None,
    epsilon_max: float,
    require: tuple[str, str],
) -> VerdictResult:
    evidence = "estimated" if sampled else ("conditional" if unproved_assumptions else "proved")
    reasons = list(failures)
    if failures:
        klass = "rejected"
    elif epsilon is None:
        klass = "rejected"
        reasons.append("no boundary cell with a proven zero: B has no certified zero level set")
    elif epsilon == 0.0:
        klass = "barrier"
    elif epsilon <= epsilon_max:
        klass = "almost-barrier"
    else:
        klass = "rejected"
        reasons.append(f"ε = {epsilon:.4g} exceeds ε_max = {epsilon_max:g}")
    reasons += [f"assumed, not proved: {a}" for a in unproved_assumptions]
    meets = (
        EVIDENCE_ORDER[evidence] >= EVIDENCE_ORDER[require[0]]
        and CLASS_ORDER[klass] >= CLASS_ORDER[require[1]]
    )
    return VerdictResult(evidence, klass, epsilon, meets, reasons)
