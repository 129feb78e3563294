"""VNN-LIB properties for one cell: "x in the cell, w in W, …, and the condition fails".

VNN-LIB (the SMT-LIB fragment of VNN-COMP) declares the flattened graph inputs ``X_i`` and
outputs ``Y_j`` as reals, bounds every input by a box, and asserts output constraints; a
verifier answers *sat* (a counterexample exists) or *unsat*. Here the property is the
*negation* of what the checker failed to prove, so **unsat certifies the cell**:

    boundary:  x ∈ cell, w ∈ W, h ∈ H, s ∈ S,  [B(x) = 0,]  L_f B(x, …) ≤ τ
    γ form:    x ∈ cell, w ∈ W, h ∈ H, s ∈ S,  B(x) ≥ 0,     L_f B + γ B ≤ τ

Numbers are written as plain decimals rounded *outward* (lower bounds down, upper bounds and
τ up), so the real box read contains the float cell and the real threshold is at least τ:
an unsat answer about the file is an unsat answer about the cell.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from decimal import Decimal
from fractions import Fraction
from typing import Literal

from abfcert.exchange.lie_graph import Variable


def decimal(x: float, direction: Literal["down", "up"]) -> str:
    """A short plain decimal ``d`` with ``d ≤ x`` (down) or ``d ≥ x`` (up), as reals."""
    x = float(x)  # numpy scalars repr differently
    if not math.isfinite(x):
        raise ValueError(f"{x} has no decimal")
    toward = -math.inf if direction == "down" else math.inf
    y = x
    while True:
        d = Fraction(repr(y))  # the shortest decimal that reads back as y
        if (d <= Fraction(x)) if direction == "down" else (d >= Fraction(x)):
            return "0" if d == 0 else format(Decimal(repr(y)), "f")
        y = math.nextafter(y, toward)  # one ulp outward: its decimal is strictly beyond x
        if not math.isfinite(y):  # ±max float: its exact expansion, long but exact
            return format(Decimal(x), "f")


def property_text(
    variables: Sequence[Variable],
    cell_lo: Sequence[float],
    cell_hi: Sequence[float],
    *,
    tau: float,
    gamma: bool,
    zero_crossing: bool,
    comments: Sequence[str] = (),
) -> str:
    """The VNN-LIB text for one cell (``cell_lo/hi`` over the domain dimensions, which are the
    first inputs)."""
    lines = [f"; {c}" for c in comments]
    lines += [f"(declare-const X_{i} Real)" for i in range(len(variables))]
    lines += ["(declare-const Y_0 Real)", "(declare-const Y_1 Real)", ""]
    for i, v in enumerate(variables):
        lo, hi = (cell_lo[i], cell_hi[i]) if i < len(cell_lo) else (v.lo, v.hi)
        where = "in the cell" if i < len(cell_lo) else f"{v.kind} interval"
        lines.append(f"; X_{i} = {v.name} ({where})")
        lines.append(f"(assert (>= X_{i} {decimal(lo, 'down')}))")
        lines.append(f"(assert (<= X_{i} {decimal(hi, 'up')}))")
    lines.append("")
    if gamma:
        lines.append("; somewhere in the cell with B >= 0: L_f B + gamma*B <= tau")
        lines.append("(assert (>= Y_1 0))")
    elif zero_crossing:
        lines.append("; somewhere in the cell with B = 0: L_f B <= tau")
        lines += ["(assert (>= Y_1 0))", "(assert (<= Y_1 0))"]
    else:
        lines.append("; somewhere in the cell: L_f B <= tau")
    lines.append(f"(assert (<= Y_0 {decimal(tau, 'up')}))")
    return "\n".join(lines) + "\n"
