"""Verdicts (evidence × class) and the claim sentence.

Evidence: ``proved`` (interval mode, every assumption proved), ``conditional`` (interval mode,
an assumption such as H not proved — named), ``estimated`` (sampled mode). Class: ``barrier``
(ε = 0), ``almost-barrier`` (ε ≤ ε_max), ``rejected`` (separation, enclosure or the
cross-check fails, or ε > ε_max). ε_max is the checker's setting, never the candidate's.
"""

from __future__ import annotations

from dataclasses import dataclass

from abfcert.check.settings import CLASS_ORDER, EVIDENCE_ORDER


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


def claim_sentence(
    *,
    disturbances: list[tuple[str, float, float]],
    hidden: list[str],
    hidden_proved: bool | None,
    tau: float,
    loop: str,
    condition: str,
    gamma: float | None,
    sampled: bool,
    certified: int,
    cross_checked: bool | None,
) -> tuple[str, str, list[str], list[str]]:
    """(text, symbols, assumptions, estimated) — nothing in a report may claim more."""
    w_text = "".join(f" and every {n} ∈ [{a:g}, {b:g}]" for n, a, b in disturbances)
    # the sampled mode evaluates one hidden state per cell (its nearest recorded full state),
    # never the whole box H: the sentence must not claim more
    nearest = sampled and bool(hidden)
    h_text = (
        " and the hidden state of the cell's nearest recorded full state"
        if nearest
        else (" and every hidden state in H" if hidden else "")
    )
    cond_sym = "L_f B(x) > τ" if condition == "boundary" else f"L_f B(x) + {gamma:g}·B(x) > τ"
    verb = "is estimated (sampled mode, not proved) to hold" if sampled else "holds"
    text = (
        f"For every x in the {certified:,} certified boundary cells with B(x) = 0"
        f"{w_text}{h_text}, {cond_sym} with τ = {tau:g}; this {verb} for the "
        f"{'continuous-time feedback loop' if loop == 'continuous' else 'sample-and-hold loop'}"
        " with the controls saturated to the actuator box."
    )
    h_sym = ", h = h_nn(x)" if nearest else (", ∀h ∈ H" if hidden else "")
    symbols = f"∀x ∈ C ∩ {{B = 0}}, ∀w ∈ W{h_sym}: {cond_sym}, τ = {tau!r}"
    assumptions = []
    if nearest:
        assumptions.append(
            "at each boundary cell the hidden states are those of its nearest recorded full "
            "state (not proved)"
        )
    elif hidden and not hidden_proved:
        assumptions.append("the hidden states stay in H (not proved)")
    if cross_checked is None:
        assumptions.append("the candidate's own equations model the vehicle (not cross-checked)")
    estimated = ["ε_area (surface-area share of the leaks)"]
    if sampled:
        estimated.insert(0, "every Lie-derivative bound (finite differences of transitions)")
    return text, symbols, assumptions, estimated
