"""The checker's own settings: never taken from the untrusted candidate."""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field
from typing import Literal

Evidence = Literal["proved", "conditional", "estimated"]
VerdictClass = Literal["barrier", "almost-barrier", "rejected"]

EVIDENCE_ORDER: dict[str, int] = {"proved": 2, "conditional": 1, "estimated": 0}
CLASS_ORDER: dict[str, int] = {"barrier": 2, "almost-barrier": 1, "rejected": 0}

DEFAULT_EPSILON_MAX = 0.01
DEFAULT_TAU = 1e-9
DEFAULT_DEPTH = 30
"""The deepest refinement level. Refinement is adaptive: a cell is refined until it is
decided or its leaf budget is spent, so this is only a backstop (30 halvings of a cell are
about the float64 resolution of a unit cell edge over 2^22 cells)."""
DEFAULT_MAX_LEAVES_PER_CELL = 4096
DEFAULT_MAX_LEAVES_TOTAL = 16_000_000
"""The leaf budget of the whole grid (shared out equally over the cells left open after their
own bound, when it is tighter than the per-cell budget)."""
DEFAULT_WITNESS_LEAVES = 4
DEFAULT_WITNESS_DEPTH = 40


def default_workers() -> int:
    return max(
        1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    )


@dataclass(frozen=True)
class Settings:
    """Everything that can change a result; all recorded in the certificate."""

    mode: Literal["interval", "sampled"] = "interval"
    depth: int = DEFAULT_DEPTH
    tau: float = DEFAULT_TAU
    epsilon_max: float = DEFAULT_EPSILON_MAX
    epsilon_max_source: str = "default"
    require: tuple[str, str] = ("proved", "almost-barrier")
    witness_depth: int = DEFAULT_WITNESS_DEPTH  # witness boxes shrink to (leaf width)/2^(k+1)
    witness_leaves: int = DEFAULT_WITNESS_LEAVES  # leaves searched per uncertified cell
    max_leaves_per_cell: int = DEFAULT_MAX_LEAVES_PER_CELL
    max_leaves_total: int = DEFAULT_MAX_LEAVES_TOTAL  # 0: no global budget
    side_leaves_per_cell: int = 0  # enclosure and separation's budget; 0: max_leaves_per_cell
    tight: bool = True  # a test-only switch: False uses plain IBP everywhere
    split: Literal["all", "cyclic"] = "all"  # refinement: 2^d children a level, or 2 (see refine)
    lie_bound: Literal["interval", "affine"] = "interval"  # affine: ∩ the form of check.lie_form
    split_disturbances: bool = False  # refinement splits W too (see refine.split_columns)
    monotone_controls: bool = False  # affine: L_f B's lower bound by its monotonicity in u
    chunk_size: int = 0  # cells per chunk; 0: automatic, aligned to the classification blocks
    workers: int = field(default_factory=default_workers)
    near_boundary_only: bool = False  # the learner's quick loop: no refinement, no extras
    search: bool = True  # False in `verify --recheck`: recorded witnesses are re-proved instead
    stop_at: tuple[tuple[int, int], ...] = ()  # recheck: (cell, depth) where a witness stopped it

    @property
    def side_budget(self) -> int:
        """The leaf budget of one cell in the side conditions (enclosure and separation): a
        few cells there may need far more leaves than a boundary cell is given."""
        return self.side_leaves_per_cell or self.max_leaves_per_cell

    def recorded(self) -> dict[str, object]:
        """The settings that define the result (execution details excluded)."""
        d = asdict(self)
        for k in ("chunk_size", "workers", "search", "stop_at"):
            d.pop(k)
        d["require"] = list(self.require)
        return d
