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


@dataclass(frozen=True)
class Findings:
    """What the check established against the candidate, for the verdict line: how many
    violations of the boundary condition were proved, and for each failed requirement whether
    its failure was *proved* (a point of the wrong sign) or only not proved right."""

    violations: int
    enclosure_failed: int
    enclosure_proven: int
    separation_failed: list[tuple[str, int, int]]  # (box, cells not proved, proven failures)
    cross_check_failed: bool
    gamma_failures: int


def _pct(x: float) -> str:
    return f"{100 * x:.3g} %"


def proven_items(f: Findings) -> list[str]:
    """Everything proved wrong, one phrase each."""
    out = []
    if f.violations:
        out.append(
            f"{f.violations:,} proven violation{'s' if f.violations > 1 else ''} of L_f B > τ"
        )
    if f.enclosure_proven:
        out.append(f"B ≥ 0 proved at a point of {f.enclosure_proven:,} cells touching ∂D")
    for box, _, proven in f.separation_failed:
        if proven:
            sign = "B < 0" if box.startswith("initial") else "B ≥ 0"
            out.append(f"{sign} proved at a point of {proven:,} cells of the {box}")
    if f.cross_check_failed:
        out.append("the embedded equations differ from the built-in model (cross-check)")
    return out


def summary(v: VerdictResult, epsilon_max: float, f: Findings) -> tuple[str | None, list[str], str]:
    """(rejection, proven, one line): for a rejected candidate whether anything was proved
    wrong, what, and the verdict in words that claim no more than that."""
    proven = proven_items(f)
    eps = "n/a" if v.epsilon is None else _pct(v.epsilon)
    if v.klass != "rejected":
        bound = "" if v.klass == "barrier" else f" ≤ ε_max = {_pct(epsilon_max)}"
        return None, proven, f"{v.evidence} {v.klass} (ε = {eps}{bound})"
    if v.evidence == "estimated":  # the sampled mode neither proves nor refutes anything
        causes = [r for r in v.reasons if not r.startswith("assumed")]
        return None, proven, f"rejected (estimated) — {'; '.join(causes) or f'ε = {eps}'}"
    if proven:
        extra = ""
        if v.epsilon is not None:
            over = f" exceeds ε_max = {epsilon_max:g}" if v.epsilon > epsilon_max else ""
            extra = f" (ε = {eps}{over})"
        return "proven", proven, f"rejected — {'; '.join(proven)}{extra}"
    causes = []
    if f.enclosure_failed:
        causes.append(
            f"enclosure not proved on {f.enclosure_failed:,} cells touching ∂D, none proved wrong"
        )
    for box, failed, _ in f.separation_failed:
        causes.append(f"separation not proved on {failed:,} cells of the {box}, none proved wrong")
    if f.gamma_failures:
        causes.append(f"L_f B + γB > τ not proved on {f.gamma_failures:,} cells inside")
    if v.epsilon is None:
        causes.append("no certified zero level of B")
    elif v.epsilon > epsilon_max:
        causes.append(f"ε = {eps} undecided exceeds ε_max = {epsilon_max:g}, no violation proven")
    return "not proven", proven, f"rejected — {'; '.join(causes) or 'not proved'}"
