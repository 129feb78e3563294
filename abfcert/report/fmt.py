"""Number formatting shared by the tables, the figures and the templates (jinja filters)."""

from __future__ import annotations

import math
from collections.abc import Sequence


def num(x: float | int | None, digits: int = 4) -> str:
    """``x`` with ``digits`` significant digits; ``—`` for a missing value."""
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return f"{x:,}"
    if not math.isfinite(x):
        return str(x)
    return f"{x:.{digits}g}"


def pct(share: float | None, digits: int = 3) -> str:
    """A share in [0, 1] as a percentage; ``—`` when missing."""
    if share is None:
        return "—"
    return f"{100.0 * share:.{digits}g} %"


def interval(lo: float, hi: float, digits: int = 4) -> str:
    return f"[{num(lo, digits)}, {num(hi, digits)}]"


def box(dims: Sequence[str], lo: Sequence[float], hi: Sequence[float], digits: int = 4) -> str:
    """``x ∈ [a, b], y ∈ [c, d]`` for a box over named dimensions."""
    return ", ".join(
        f"{d} ∈ {interval(a, b, digits)}" for d, a, b in zip(dims, lo, hi, strict=True)
    )


def point(dims: Sequence[str], x: Sequence[float], digits: int = 6) -> str:
    return ", ".join(f"{d} = {num(v, digits)}" for d, v in zip(dims, x, strict=True))


def yes_no(flag: bool | None) -> str:
    return "—" if flag is None else ("yes" if flag else "no")


def label(dim: str, unit: str) -> str:
    """An axis label: the dimension with its unit in brackets when there is one."""
    return f"{dim} [{unit}]" if unit else dim
