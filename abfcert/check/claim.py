"""What a certificate says was proved, in words and symbols, and the candidate's own claims
beside the re-derived values (compared, never trusted). Nothing in a report may claim more
than the claim sentence."""

from __future__ import annotations

from abfcert.schema import certificate as cm
from abfcert.schema.candidate import Candidate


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
    dt: float | None = None,
    precision: str | None = None,
    external: str | None = None,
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
    if loop == "continuous":
        loop_text = "continuous-time feedback loop"
    else:
        loop_text = (
            f"sample-and-hold loop (the control computed from the state at the start of each "
            f"period of Δt = {dt:g} s and held over it, for every such held control)"
        )
    exec_text = {
        "float32": ", the controller network as it executes in IEEE float32 (its rounding "
        "enclosed a priori)",
        "float64": ", the controller network evaluated exactly",
    }.get(precision or "", "")
    if external is not None:
        exec_text = (
            f", the external controller {external} acting as the driver's transitions record"
        )
    text = (
        f"For every x in the {certified:,} certified boundary cells with B(x) = 0"
        f"{w_text}{h_text}, {cond_sym} with τ = {tau:g}; this {verb} for the {loop_text}"
        f" with the controls saturated to the actuator box{exec_text}."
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
    if external is not None:
        assumptions.append(
            f"the external controller {external} acts as the driver that answered the queries "
            "ran it (abfcert never evaluated it)"
        )
    if cross_checked is None:
        # the sampled mode never reads the equations: its f comes from the transitions
        assumptions.append(
            "the driver's transitions are the vehicle's own (the estimate reads f from them, "
            "never from the candidate's equations, which are not cross-checked)"
            if sampled
            else "the candidate's own equations model the vehicle (not cross-checked)"
        )
    estimated = ["ε_area (surface-area share of the leaks)"]
    if sampled:
        estimated.insert(0, "every Lie-derivative bound (finite differences of transitions)")
    return text, symbols, assumptions, estimated


def compare_claims(cand: Candidate, eps: float | None, klass: str) -> list[cm.ClaimComparison]:
    """The trainer's claims (ε, certified share, verdict) beside the checker's values."""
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
