"""The monitor builder's settings: never taken from the untrusted candidate."""

from __future__ import annotations

from dataclasses import dataclass, field

from abfcert.check.settings import default_workers
from abfcert.monitor.levels import MAX_STEPS

DEFAULT_STEPS = 50
DEFAULT_SUBSTEPS = 4
DEFAULT_REFINE_DEPTH = 1
DEFAULT_CHUNK = 4096
DEFAULT_FINE_BUDGET = 2_000_000


@dataclass(frozen=True)
class MonitorSettings:
    """``steps`` N (periods of the horizon), ``dt`` the control period (s), ``substeps`` of the
    Picard enclosure per period, ``refine_depth`` rounds of splitting the boxes that mark a
    cell.
    ``grid_refine``: sub-cells per base cell along each dimension for the monitor's grid
    (:mod:`abfcert.monitor.mesh`), or ``None`` to choose them within ``fine_budget`` sub-cells
    (:mod:`abfcert.monitor.factors`); ``fine_budget`` also caps the boxes a refinement round
    adds. ``workers`` and ``chunk_size`` never change a result."""

    steps: int = DEFAULT_STEPS
    dt: float = 0.01
    substeps: int = DEFAULT_SUBSTEPS
    refine_depth: int = DEFAULT_REFINE_DEPTH
    grid_refine: tuple[int, ...] | None = None
    fine_budget: int = DEFAULT_FINE_BUDGET
    workers: int = field(default_factory=default_workers)
    chunk_size: int = DEFAULT_CHUNK

    def __post_init__(self) -> None:
        if not 1 <= self.steps <= MAX_STEPS:
            raise ValueError(f"steps must be in 1 … {MAX_STEPS}")
        if not (self.dt > 0 and self.dt <= 10):
            raise ValueError("dt must be in (0, 10] seconds")
        if not 1 <= self.substeps <= 64:
            raise ValueError("substeps must be in 1 … 64")
        if not 0 <= self.refine_depth <= 6:
            raise ValueError("refine_depth must be in 0 … 6")
        if self.grid_refine is not None and (
            not self.grid_refine or min(self.grid_refine) < 1 or max(self.grid_refine) > 64
        ):
            raise ValueError("grid refinement factors must be in 1 … 64")
        if self.workers < 1 or self.chunk_size < 1:
            raise ValueError("workers and chunk_size must be positive")
