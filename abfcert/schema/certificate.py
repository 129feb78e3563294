"""The certificate payload: an in-toto Statement v1 whose predicate is :class:`Predicate`.

Everything a reviewer needs to audit a check: the candidate's digest, the checker and its
environment, every setting, the counts and both ε's, separation, enclosure, hidden-state and
cross-check results, the leaking regions with their witnesses, the verdict with its threshold
and its source, the claim in words and symbols, the candidate's claims beside the re-derived
values, and digests that let ``verify --recheck`` compare per-cell decisions. Bounds that a
re-checker must reproduce exactly also appear as ``float.hex()``.
"""

from __future__ import annotations

from typing import Final, Literal

from pydantic import Field

from abfcert.schema.common import Strict

CERTIFICATE_VERSION: Final = "abfcert/certificate/v1"
PREDICATE_TYPE: Final = "https://abfcert.dev/certificate/v1"
STATEMENT_TYPE: Final = "https://in-toto.io/Statement/v1"

Evidence = Literal["proved", "conditional", "estimated"]
Klass = Literal["barrier", "almost-barrier", "rejected"]


class CandidateRef(Strict):
    name: str
    sha256: str = Field(pattern=r"^[0-9a-f]{64}$")
    schema_version: str


class CheckerInfo(Strict):
    name: Literal["abfcert"] = "abfcert"
    version: str
    dependencies: dict[str, str]
    environment: dict[str, str]
    fingerprint: str = Field(
        description="sha256 of the environment: hex bounds compare only when equal"
    )


class SettingsRecord(Strict):
    mode: Literal["interval", "sampled"]
    depth: int
    tau: float
    tau_hex: str
    epsilon_max: float
    epsilon_max_source: str
    require: list[str]
    witness_depth: int
    max_leaves_per_cell: int
    witness_leaves: int = Field(default=1, description="leaves searched per uncertified cell")
    max_leaves_total: int = Field(default=0, description="leaf budget of the grid (0: none)")
    side_leaves_per_cell: int = Field(
        default=0,
        description="leaf budget of one cell in the enclosure and separation proofs "
        "(0: max_leaves_per_cell)",
    )
    tight: bool
    split: Literal["all", "cyclic"] = Field(
        default="all",
        description="refinement: every leaf into its 2^d children a level (all), or into two "
        "halves along one dimension, the dimensions in turn (cyclic)",
    )
    monotone_controls: bool = Field(
        default=False,
        description="the affine Lie bound's lower bound also at CROWN's linear bounds of the "
        "controls, where L_f B is proved monotone in them over the leaf",
    )
    lie_bound: Literal["interval", "affine"] = Field(
        default="interval",
        description="the Lie-derivative bound: the interval dot product (interval), or that "
        "intersected with its affine-arithmetic form over the leaf (affine)",
    )
    split_disturbances: bool = Field(
        default=False,
        description="the refinement splits the disturbances' box W as it splits the leaves "
        "(every leaf's condition then holds over its piece of W; the pieces cover W)",
    )
    near_boundary_only: bool
    rounding: str
    batch_rows: int


class GridRecord(Strict):
    dims: list[str]
    cells: list[int]
    total: int
    lo: list[float]
    hi: list[float]
    leaves_examined: int
    refined_cells: int


class Counts(Strict):
    outside: int
    inside: int
    boundary: int = Field(description="cells where B's bounds contain 0")
    certified: int
    certified_with_zero: int
    uncertified: int
    undecided: int
    violation: int
    proven_zero: int
    searched: int


class ClassEpsilon(Strict):
    axis: int
    dim: str
    uncertified: int
    denominator: int
    epsilon: float | None


class Epsilon(Strict):
    cells: float | None = Field(
        description="uncertified / (uncertified + certified with a proven zero)"
    )
    numerator: int
    denominator: int
    per_class: list[ClassEpsilon]
    verdict_value: float | None = Field(description="the largest class value (used by the verdict)")
    area_estimate: float | None = Field(
        description="ESTIMATE: leaking share of the zero set's area"
    )
    area_note: str


class Box(Strict):
    lo: list[float]
    hi: list[float]


class Witness(Strict):
    cell: int
    box: Box
    p_minus: list[float]
    p_plus: list[float]
    fixed: dict[str, float] = Field(description="every non-domain variable fixed to one value")
    lie_upper: float
    lie_upper_hex: str
    p_minus_hex: list[str]
    p_plus_hex: list[str]
    box_hex: list[list[str]]
    level: int = Field(
        default=0, description="refinement depth of the cell when the witness was found"
    )


class LeakingRegion(Strict):
    id: int
    cells: int
    share_of_boundary: float
    box: Box
    worst_lie_lower: float | None
    proven: bool
    witness: Witness | None


class BoxCheck(Strict):
    index: int
    cells: int
    proved: bool
    failed_cells: int
    worst_bound: float | None
    worst_bound_hex: str | None
    failing_cells: list[int] = Field(default_factory=list, description="first 100 cells not proved")
    proven_failures: int = Field(
        default=0, description="cells where the wrong sign of B was proved at a point"
    )
    leaves_examined: int = Field(default=0, description="boxes bounded, refinement included")


class SampleStats(Strict):
    count: int
    share: float | None


class Separation(Strict):
    proved: bool
    unsafe: list[BoxCheck]
    initial: list[BoxCheck]
    safe_holdout_inside: SampleStats
    unsafe_samples_outside: SampleStats
    volume_share_lower: float
    volume_share_upper: float
    volume_share_estimate: float


class Enclosure(Strict):
    rule: str
    proved: bool
    cells_checked: int
    failed: int
    worst_upper: float | None
    failing_cells: list[int]
    proven_failures: int = Field(default=0, description="cells with B ≥ 0 proved at a point")
    proven_cells: list[int] = Field(default_factory=list, description="first 100 of them")
    leaves_examined: int = Field(default=0, description="boxes bounded, refinement included")


class ConditionRecord(Strict):
    """The claimed condition; for the γ form also its proof on the cells inside {B ≥ 0}."""

    kind: Literal["boundary", "gamma"]
    gamma: float | None
    interior_cells: int
    interior_failures: int


class Hidden(Strict):
    applies: bool
    proved: bool | None
    dims: list[str]
    box: Box | None
    faces_checked: int
    failed: int
    recorded_outside_share: float | None
    assumption: str | None
    proven_outward: int = Field(
        default=0, description="(cell, face) pairs where the hidden flow provably leaves H"
    )


class CrossCheckItem(Strict):
    name: str
    passed: bool
    detail: str
    max_abs_error: float | None = None
    max_rel_error: float | None = None


class CrossCheck(Strict):
    performed: bool
    passed: bool | None
    model: str
    reason: str
    items: list[CrossCheckItem]


class SideCondition(Strict):
    description: str
    proved: bool
    boxes: int


class Preconditions(Strict):
    passed: bool
    barrier_c1: bool
    side_conditions: list[SideCondition]
    notes: list[str]


class Verdict(Strict):
    evidence: Evidence
    klass: Klass
    epsilon: float | None
    epsilon_max: float
    epsilon_max_source: str
    require: list[str]
    meets_requirement: bool
    reasons: list[str]
    rejection: Literal["proven", "not proven"] | None = Field(
        default=None,
        description="for a rejected candidate: whether something was proved wrong, or only not "
        "proved right",
    )
    proven: list[str] = Field(default_factory=list, description="what was proved wrong")
    summary: str = Field(default="", description="the verdict in one line")


class Refinement(Strict):
    """Adaptive refinement: each cell left open by its own bound is refined until decided or
    its leaf budget is spent."""

    max_depth: int
    leaf_budget_per_cell: int
    leaf_budget_total: int
    open_cells: int = Field(description="boundary cells not certified by their own bound")
    leaves_examined: int
    depth_needed: list[int] = Field(
        description="boundary cells by the depth of their final leaves (index = depth)"
    )
    budget_exhausted: int = Field(description="cells whose leaf budget stopped the refinement")
    budget_exhausted_cells: list[int] = Field(description="first 100 of them")
    searched_cells: int


class Claim(Strict):
    text: str
    symbols: str
    equations: dict[str, str]
    parameters: dict[str, float]
    loop: str
    assumptions: list[str]
    estimated: list[str]


class ClaimComparison(Strict):
    name: str
    claimed: float | str | None
    derived: float | str | None
    agrees: bool | None


class Histogram(Strict):
    edges: list[float]
    counts: list[int]
    below: int
    above: int


class Decisions(Strict):
    encoding: Literal["zlib+base64:uint8:C"] = "zlib+base64:uint8:C"
    codes: dict[str, int]
    data: str
    sha256: str


class Digests(Strict):
    decisions_sha256: str
    boundary_sha256: str = Field(description="per boundary cell: index, zero pair, status")
    bounds_sha256: str = Field(
        description="float64 bytes of the boundary bounds; same fingerprint only"
    )


class ZeroPoint(Strict):
    cell: int
    pair: int


class Sampled(Strict):
    transitions_sha256: str | None
    constants: dict[str, float]
    queried_cells: int
    cells_without_data: int
    max_distance: float | None
    constant_checks: list[ClaimComparison]


class Timings(Strict):
    wall_seconds: float
    stages: dict[str, float]


class Predicate(Strict):
    schema_version: Literal["abfcert/certificate/v1"] = CERTIFICATE_VERSION
    issued_at: str
    candidate: CandidateRef
    checker: CheckerInfo
    settings: SettingsRecord
    grid: GridRecord
    counts: Counts
    epsilon: Epsilon
    lie_histogram: Histogram
    leaking_regions: list[LeakingRegion]
    regions_total: int
    witnesses: list[Witness] = Field(description="every proven violation (re-verified by recheck)")
    separation: Separation
    enclosure: Enclosure
    condition: ConditionRecord
    hidden: Hidden
    cross_check: CrossCheck
    preconditions: Preconditions
    verdict: Verdict
    claim: Claim
    candidate_claims: list[ClaimComparison]
    decisions: Decisions
    zero_points_sample: list[ZeroPoint]
    digests: Digests
    sampled: Sampled | None = None
    refinement: Refinement | None = None
    timings: Timings


class Subject(Strict):
    name: str
    digest: dict[str, str]


class Statement(Strict):
    type_: Literal["https://in-toto.io/Statement/v1"] = Field(alias="_type", default=STATEMENT_TYPE)
    subject: list[Subject]
    predicateType: Literal["https://abfcert.dev/certificate/v1"] = PREDICATE_TYPE
    predicate: Predicate
