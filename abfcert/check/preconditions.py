"""Preconditions, checked before any cell: well-definedness of the model and the controller
over the whole domain × H × U × W (every side condition the expression compiler emitted is
proved, or the candidate is refused naming the field), and the symbolic cross-check of built-in
models' embedded equations."""

from __future__ import annotations

from dataclasses import dataclass

from abfcert.check.problem import AnalyticPolicy, Problem
from abfcert.errors import IllDefinedModelError
from abfcert.interval.compiler import SideConditionResult, prove_side_conditions
from abfcert.systems.crosscheck import CrossCheckResult, cross_check

CROSS_CHECKED_MODELS = ("kinematic_bicycle", "dynamic_bicycle")


@dataclass(frozen=True)
class PreconditionReport:
    side_conditions: list[SideConditionResult]
    cross_check: CrossCheckResult | None
    cross_check_reason: str


def _f_box(p: Problem) -> list[tuple[float, float]]:
    box = [(float(p.var_lo[i]), float(p.var_hi[i])) for i in range(len(p.states))]
    box += [(float(a), float(b)) for a, b in zip(p.control_lo, p.control_hi, strict=True)]
    box += [(float(p.var_lo[c]), float(p.var_hi[c])) for c in p.disturbance_columns]
    return box


def prove_well_defined(p: Problem) -> list[SideConditionResult]:
    """Prove every side condition of f and of an analytic controller; refuse otherwise."""
    results = prove_side_conditions(p.f, _f_box(p))
    if isinstance(p.policy, AnalyticPolicy):
        var_box = [(float(a), float(b)) for a, b in zip(p.var_lo, p.var_hi, strict=True)]
        results += prove_side_conditions(p.policy.program, var_box)
    for r in results:
        if not r.proved:
            where = r.condition.context or "system.equations"
            raise IllDefinedModelError(
                f"{r.condition.describe().split(': ', 1)[-1]} over the whole domain × controls × "
                "disturbances, and it could not be proved (the model may be singular there)",
                field=where,
            )
    return results


def run_cross_check(p: Problem) -> tuple[CrossCheckResult | None, str]:
    sysm = p.candidate.system
    if sysm.model not in CROSS_CHECKED_MODELS:
        return None, "custom equations are not cross-checked"
    domain = {s: (float(p.var_lo[i]), float(p.var_hi[i])) for i, s in enumerate(p.states)}
    for u in sysm.controls:
        domain[u.name] = (u.lo, u.hi)
    for w in sysm.disturbances:
        domain[w.name] = (w.lo, w.hi)
    result = cross_check(sysm.model, sysm.equations, sysm.parameters, domain=domain)
    return result, "derived from the Cartesian bicycle on straight and circular paths"


def check_preconditions(p: Problem) -> PreconditionReport:
    side = prove_well_defined(p)
    cc, reason = run_cross_check(p)
    return PreconditionReport(side, cc, reason)
