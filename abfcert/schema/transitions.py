"""Files exchanged with simulators in the sampled mode.

The checker never drives a simulator. ``abfcert check --emit-queries q.json`` writes a
:class:`QuerySet` (the states it wants a transition from); a driver answers with a
:class:`TransitionSet` (what actually happened from each state it could reach), which
``abfcert check --transitions t.json`` consumes. Recorded datasets (e.g. TORCS laps) use the
same :class:`TransitionSet` without query indices.
"""

from __future__ import annotations

from typing import Final, Literal

from pydantic import Field, model_validator

from abfcert.schema.common import FiniteFloat, Limits, Name, Strict

QUERIES_VERSION: Final = "abfcert/queries/v1"
TRANSITIONS_VERSION: Final = "abfcert/transitions/v1"


class QuerySet(Strict):
    """States the sampled mode needs a one-step transition from."""

    schema_version: Literal["abfcert/queries/v1"] = QUERIES_VERSION
    candidate_sha256: str = Field(pattern=r"^[0-9a-f]{64}$")
    system: str = Field(max_length=200, description="model name or 'custom'")
    states: list[Name] = Field(
        min_length=1, max_length=Limits.MAX_DIMS, description="full-state column order of `points`"
    )
    disturbances: list[Name] = Field(
        default_factory=list,
        max_length=Limits.MAX_DIMS,
        description="disturbance columns of `disturbance_values` (a driver that cannot set them "
        "answers with what its simulator had, and says so in the transition set)",
    )
    dt: FiniteFloat = Field(gt=0, description="time step the transitions must use (s)")
    points: list[list[FiniteFloat]] = Field(max_length=Limits.MAX_TRANSITIONS)
    disturbance_values: list[list[FiniteFloat]] | None = None

    @model_validator(mode="after")
    def _shape(self) -> QuerySet:
        n = len(self.states)
        for i, p in enumerate(self.points):
            if len(p) != n:
                raise ValueError(f"points[{i}] has {len(p)} entries, expected {n}")
        if self.disturbances:
            if self.disturbance_values is None or len(self.disturbance_values) != len(self.points):
                raise ValueError("disturbance_values needs one row per point")
            for i, w in enumerate(self.disturbance_values):
                if len(w) != len(self.disturbances):
                    raise ValueError(f"disturbance_values[{i}] has {len(w)} entries")
        elif self.disturbance_values is not None:
            raise ValueError("disturbance_values needs disturbances")
        return self


class TransitionSet(Strict):
    """One-step transitions ``state --dt--> next_state`` under the certified controller.

    ``query`` (optional) gives, per record, the index of the query it answers; ``exact`` says
    whether the simulator was placed exactly at the queried state (``state`` then equals the
    query point) or the record is the nearest recorded transition."""

    schema_version: Literal["abfcert/transitions/v1"] = TRANSITIONS_VERSION
    system: str = Field(max_length=200)
    source: str = Field(
        max_length=500, description="who produced it, e.g. 'abfcert driver kinematic'"
    )
    states: list[Name] = Field(min_length=1, max_length=Limits.MAX_DIMS)
    dt: FiniteFloat = Field(gt=0)
    state: list[list[FiniteFloat]] = Field(max_length=Limits.MAX_TRANSITIONS)
    next_state: list[list[FiniteFloat]] = Field(max_length=Limits.MAX_TRANSITIONS)
    disturbances: list[Name] = Field(default_factory=list, max_length=Limits.MAX_DIMS)
    disturbance_values: list[list[FiniteFloat]] | None = Field(
        default=None, description="per record, the disturbance values the simulator used (if known)"
    )
    query: list[int] | None = None
    exact: bool = False
    episode: list[int] | None = Field(
        default=None, description="optional episode id per record (recorded datasets)"
    )

    @model_validator(mode="after")
    def _shape(self) -> TransitionSet:
        n = len(self.states)
        if len(self.state) != len(self.next_state):
            raise ValueError("state and next_state must have the same number of records")
        for name, rows in (("state", self.state), ("next_state", self.next_state)):
            for i, r in enumerate(rows):
                if len(r) != n:
                    raise ValueError(f"{name}[{i}] has {len(r)} entries, expected {n}")
        for name, col in (("query", self.query), ("episode", self.episode)):
            if col is not None and len(col) != len(self.state):
                raise ValueError(f"{name} must have one entry per record")
        if self.disturbance_values is not None:
            if len(self.disturbance_values) != len(self.state):
                raise ValueError("disturbance_values must have one row per record")
            for i, w in enumerate(self.disturbance_values):
                if len(w) != len(self.disturbances):
                    raise ValueError(f"disturbance_values[{i}] has {len(w)} entries")
        return self
