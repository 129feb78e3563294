"""The monitor file: an in-toto Statement v1 about a certificate, whose predicate is
:class:`MonitorPredicate`.

It records what the runtime monitor needs and what a reviewer needs to trust it: the
certificate it was built from (the SHA-256 of the signed envelope bytes, and the candidate's
digest), the grid (the certificate's own), the horizon N and the control period Δt, the loop
and every assumption (disturbance box, hidden-state box, signals, the equations), the builder's
settings, and per cell its *level* (compressed like the certificate's decisions): 0 for a
dangerous cell, k ∈ 1…N when danger may be reached in the k-th period, N + 1 for "not within N
periods". A state in a cell of level ℓ ≥ 1 is safe for ℓ − 1 periods.
"""

from __future__ import annotations

from typing import Final, Literal

from pydantic import Field, model_validator

from abfcert.schema.certificate import CheckerInfo, Timings
from abfcert.schema.common import FiniteFloat, Limits, Name, Strict

MONITOR_VERSION: Final = "abfcert/monitor/v1"
MONITOR_PREDICATE_TYPE: Final = "https://abfcert.dev/monitor/v1"
STATEMENT_TYPE: Final = "https://in-toto.io/Statement/v1"
MAX_STEPS: Final = 254
LEVEL_ENCODING: Final = "zlib+base64:uint8:C"
MAX_MONITOR_CELLS: Final = 64_000_000


class CertificateRef(Strict):
    """The certificate the monitor was built from (and, through it, the candidate)."""

    sha256: str = Field(
        pattern=r"^[0-9a-f]{64}$", description="sha256 of the certificate file's exact bytes"
    )
    keyid: str = Field(description="the key that signed the certificate")
    candidate_name: str
    candidate_sha256: str = Field(pattern=r"^[0-9a-f]{64}$")
    evidence: Literal["proved", "conditional", "estimated"]
    klass: Literal["barrier", "almost-barrier", "rejected"]
    epsilon: float | None
    decisions_sha256: str = Field(pattern=r"^[0-9a-f]{64}$")


class MonitorGrid(Strict):
    """The certificate's grid (``cells``, C order, the checker's own float edges) and the
    monitor's grid: every cell split into ``refine[i]`` equal sub-cells along dimension i
    (``monitor_cells``); the levels are per sub-cell. ``edges_sha256`` is the digest of the
    monitor grid's float64 edges, so a reader computing other edges is refused."""

    dims: list[Name] = Field(min_length=1, max_length=Limits.MAX_DIMS)
    cells: list[int] = Field(min_length=1, max_length=Limits.MAX_DIMS)
    lo: list[FiniteFloat]
    hi: list[FiniteFloat]
    total: int = Field(ge=1, le=Limits.MAX_GRID_CELLS)
    refine: list[int]
    monitor_cells: list[int]
    monitor_total: int = Field(ge=1, le=MAX_MONITOR_CELLS)
    edges_sha256: str = Field(pattern=r"^[0-9a-f]{64}$")

    @model_validator(mode="after")
    def _shape(self) -> MonitorGrid:
        d = len(self.dims)
        if not (
            len(self.cells) == len(self.lo) == len(self.hi) == len(self.refine) == d
            and len(self.monitor_cells) == d
        ):
            raise ValueError(
                "dims, cells, lo, hi, refine and monitor_cells need one entry per dimension"
            )
        if len(set(self.dims)) != d:
            raise ValueError("dims must be distinct")
        if any(not 1 <= n <= 1_000_000 for n in self.cells) or any(
            not 1 <= r <= 64 for r in self.refine
        ):
            raise ValueError("cells per dimension must be in 1 … 1,000,000 and refine in 1 … 64")
        if [n * r for n, r in zip(self.cells, self.refine, strict=True)] != self.monitor_cells:
            raise ValueError("monitor_cells must be cells × refine")
        if _product(self.cells) != self.total or _product(self.monitor_cells) != self.monitor_total:
            raise ValueError("total and monitor_total must be the products of the cell counts")
        if not all(a < b for a, b in zip(self.lo, self.hi, strict=True)):
            raise ValueError("lo must be below hi in every dimension")
        return self


def _product(xs: list[int]) -> int:
    out = 1
    for x in xs:
        out *= x
    return out


class Horizon(Strict):
    steps: int = Field(ge=1, le=MAX_STEPS, description="N: periods of the horizon")
    dt: FiniteFloat = Field(gt=0, le=10, description="the control period Δt (s)")
    seconds: FiniteFloat = Field(ge=0, description="N·Δt")


class Range(Strict):
    name: Name
    lo: FiniteFloat
    hi: FiniteFloat


class HiddenAssumption(Strict):
    dims: list[Name]
    lo: list[FiniteFloat]
    hi: list[FiniteFloat]
    proved: bool | None = Field(description="whether the certificate proved they stay in H")


class Assumptions(Strict):
    """Everything the levels assume, in words and as data."""

    loop: Literal["sample_and_hold"] = "sample_and_hold"
    loop_text: str
    disturbances: list[Range]
    signals: list[Range]
    hidden: HiddenAssumption | None
    equations: dict[str, str]
    parameters: dict[str, float]
    controls: list[Range] = Field(description="the actuator box the controls are clipped to")
    statements: list[str] = Field(description="every assumption as a sentence")


class MonitorSettingsRecord(Strict):
    substeps: int = Field(ge=1, le=64)
    picard_iterations: int
    refine_depth: int = Field(ge=0, le=6)
    controls: str = Field(description="how the held control was bounded on cells and sub-cells")
    rounding: str


class Levels(Strict):
    """Per-cell levels over the monitor's grid, uint8 in C order, zlib-compressed and
    base64-encoded."""

    encoding: Literal["zlib+base64:uint8:C"] = LEVEL_ENCODING
    data: str = Field(max_length=200_000_000)
    sha256: str = Field(pattern=r"^[0-9a-f]{64}$", description="of the decompressed bytes")


class LevelCounts(Strict):
    per_level: list[int] = Field(description="cells at level 0, 1, …, N + 1")
    dangerous: int
    safe_for_horizon: int = Field(description="cells at level N + 1")
    may_reach: int = Field(description="cells at levels 1 … N")
    boxes: int = Field(description="boxes bounded in the last round (cells and sub-boxes)")
    refined_cells: int
    failed_boxes: int = Field(description="boxes with no proved enclosure (marked level 1)")


class Round(Strict):
    name: str
    boxes: int
    marked_cells: int
    seconds: float


class MonitorPredicate(Strict):
    schema_version: Literal["abfcert/monitor/v1"] = MONITOR_VERSION
    issued_at: str
    certificate: CertificateRef
    checker: CheckerInfo
    grid: MonitorGrid
    horizon: Horizon
    assumptions: Assumptions
    settings: MonitorSettingsRecord
    claim: str
    levels: Levels
    counts: LevelCounts
    rounds: list[Round]
    timings: Timings


class MonitorSubject(Strict):
    name: str
    digest: dict[str, str]


class MonitorStatement(Strict):
    type_: Literal["https://in-toto.io/Statement/v1"] = Field(alias="_type", default=STATEMENT_TYPE)
    subject: list[MonitorSubject] = Field(min_length=1, max_length=1)
    predicateType: Literal["https://abfcert.dev/monitor/v1"] = MONITOR_PREDICATE_TYPE
    predicate: MonitorPredicate


__all__ = [
    "LEVEL_ENCODING",
    "MAX_MONITOR_CELLS",
    "MAX_STEPS",
    "MONITOR_PREDICATE_TYPE",
    "MONITOR_VERSION",
    "Assumptions",
    "CertificateRef",
    "HiddenAssumption",
    "Horizon",
    "LevelCounts",
    "Levels",
    "MonitorGrid",
    "MonitorPredicate",
    "MonitorSettingsRecord",
    "MonitorStatement",
    "MonitorSubject",
    "Range",
    "Round",
]
