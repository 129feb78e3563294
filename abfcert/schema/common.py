"""Building blocks shared by the file formats: finite numbers, boxes, limits."""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, model_validator


def _finite(x: float) -> float:
    if not math.isfinite(x):
        raise ValueError("must be a finite number (NaN and Inf are refused)")
    return x


FiniteFloat = Annotated[float, AfterValidator(_finite)]
"""A float that is neither NaN nor ±Inf (JSON ``NaN``/``Infinity`` are refused too)."""

Name = Annotated[str, Field(pattern=r"^[A-Za-z][A-Za-z0-9_]{0,63}$")]
"""An identifier usable as a symbol in equations."""


class Limits:
    """Bounds that protect the machine; part of validation, with clear messages."""

    MAX_GRID_CELLS = 50_000_000
    MAX_DIMS = 12
    MAX_LAYER_WIDTH = 4096
    MAX_LAYERS = 16
    MAX_PARAMETERS = 4_000_000
    MAX_SAMPLES = 2_000_000
    MAX_TRANSITIONS = 5_000_000
    MAX_BOXES = 256
    MAX_EQUATION_CHARS = 4000
    MAX_EVALUATION_SAMPLES = 16  # sample trajectories per controller in an evaluation file
    MAX_EVALUATION_POINTS = 200  # points per sample trajectory
    MAX_TRACE_POINTS = 1000  # points of an evaluation's tracking trace


class Strict(BaseModel):
    """Base for every file-format model: unknown fields are errors, values are frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Interval1(Strict):
    """A closed interval ``[lo, hi]`` of reals."""

    lo: FiniteFloat
    hi: FiniteFloat

    @model_validator(mode="after")
    def _ordered(self) -> Interval1:
        if not self.lo <= self.hi:
            raise ValueError(f"lo ({self.lo}) must be <= hi ({self.hi})")
        return self


class Box(Strict):
    """An axis-aligned box: one ``[lo, hi]`` per named dimension (order given by ``dims``)."""

    dims: list[Name] = Field(min_length=1, max_length=Limits.MAX_DIMS)
    lo: list[FiniteFloat]
    hi: list[FiniteFloat]

    @model_validator(mode="after")
    def _shape(self) -> Box:
        if not (len(self.lo) == len(self.hi) == len(self.dims)):
            raise ValueError(
                f"dims, lo and hi must have one entry per dimension "
                f"(got {len(self.dims)}, {len(self.lo)}, {len(self.hi)})"
            )
        if len(set(self.dims)) != len(self.dims):
            raise ValueError("dims must be distinct")
        for d, a, b in zip(self.dims, self.lo, self.hi, strict=True):
            if not a <= b:
                raise ValueError(f"{d}: lo ({a}) must be <= hi ({b})")
        return self

    def bounds(self) -> list[tuple[float, float]]:
        return list(zip(self.lo, self.hi, strict=True))

    def is_nonempty(self) -> bool:
        return all(a < b for a, b in zip(self.lo, self.hi, strict=True))

    def contains_box(self, other: Box) -> bool:
        """Whether ``other`` (over a subset of these dims) lies inside this box."""
        index = {d: i for i, d in enumerate(self.dims)}
        for d, a, b in zip(other.dims, other.lo, other.hi, strict=True):
            if d not in index:
                return False
            i = index[d]
            if a < self.lo[i] or b > self.hi[i]:
                return False
        return True


def check_matrix(rows: list[list[float]], n_cols: int | None, what: str) -> int:
    """Validate a dense row-major matrix: rectangular, finite; returns the column count."""
    if not rows:
        raise ValueError(f"{what} must not be empty")
    width = len(rows[0])
    if n_cols is not None and width != n_cols:
        raise ValueError(f"{what} rows must have {n_cols} entries, got {width}")
    for i, r in enumerate(rows):
        if len(r) != width:
            raise ValueError(f"{what} row {i} has {len(r)} entries, expected {width}")
    return width


__all__ = [
    "Box",
    "FiniteFloat",
    "Interval1",
    "Limits",
    "Name",
    "Strict",
    "check_matrix",
]
