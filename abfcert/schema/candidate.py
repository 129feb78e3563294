"""The candidate: everything the checker needs, in one versioned JSON document.

Structural validation lives here (shapes, names, finiteness, limits that protect the machine);
meaning (equations parse in the restricted language, side conditions hold) is checked when the
candidate is loaded for checking (:mod:`abfcert.check.preconditions`). The candidate's claims
are never trusted; they are only compared with what the checker derives.
"""

from __future__ import annotations

import math
import struct
from typing import Annotated, Final, Literal

from pydantic import Field, field_validator, model_validator

from abfcert.schema.common import Box, FiniteFloat, Limits, Name, Strict, check_matrix

CANDIDATE_VERSION: Final = "abfcert/candidate/v1"

SMOOTH_ACTIVATIONS = ("tanh", "softplus", "sigmoid", "identity", "square")
CONTROLLER_ACTIVATIONS = (*SMOOTH_ACTIVATIONS, "relu", "abs")
Activation = Literal["tanh", "softplus", "sigmoid", "identity", "square", "relu", "abs"]


class Bounded(Strict):
    """A named signal with an interval of values."""

    name: Name
    lo: FiniteFloat
    hi: FiniteFloat
    unit: str = Field(default="", max_length=32)
    description: str = Field(default="", max_length=500)

    @model_validator(mode="after")
    def _ordered(self) -> Bounded:
        if not self.lo <= self.hi:
            raise ValueError(f"lo ({self.lo}) must be <= hi ({self.hi})")
        return self


class System(Strict):
    """The plant ``ẋ = f(x, u, w)``: the exact equations are always embedded."""

    model: Literal["kinematic_bicycle", "dynamic_bicycle", "custom"]
    states: list[Name] = Field(min_length=1, max_length=Limits.MAX_DIMS)
    controls: list[Bounded] = Field(min_length=1, max_length=Limits.MAX_DIMS)
    disturbances: list[Bounded] = Field(default_factory=list, max_length=Limits.MAX_DIMS)
    parameters: dict[Name, FiniteFloat] = Field(default_factory=dict, max_length=64)
    equations: dict[Name, Annotated[str, Field(max_length=Limits.MAX_EQUATION_CHARS)]]
    units: dict[Name, Annotated[str, Field(max_length=32)]] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _names(self) -> System:
        names = [
            *self.states,
            *(c.name for c in self.controls),
            *(d.name for d in self.disturbances),
        ]
        names += list(self.parameters)
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(
                f"names must be distinct across states, controls, disturbances and parameters: {dup}"
            )
        if set(self.equations) != set(self.states):
            missing = sorted(set(self.states) - set(self.equations))
            extra = sorted(set(self.equations) - set(self.states))
            raise ValueError(
                f"equations need exactly one entry per state (missing {missing}, extra {extra})"
            )
        return self


class InputMap(Strict):
    """One network input: ``(source − offset) / scale``."""

    source: Name
    offset: FiniteFloat = 0.0
    scale: FiniteFloat = 1.0

    @field_validator("scale")
    @classmethod
    def _scale(cls, v: float) -> float:
        if not abs(v) >= 1e-12:
            raise ValueError("scale must be nonzero (|scale| >= 1e-12)")
        return v


class Layer(Strict):
    """``σ(W x + b)`` with ``W`` of shape (out, in), row-major."""

    weights: list[list[FiniteFloat]] = Field(min_length=1, max_length=Limits.MAX_LAYER_WIDTH)
    bias: list[FiniteFloat] = Field(min_length=1, max_length=Limits.MAX_LAYER_WIDTH)
    activation: Activation

    @model_validator(mode="after")
    def _shape(self) -> Layer:
        width = check_matrix(self.weights, None, "weights")
        if width > Limits.MAX_LAYER_WIDTH:
            raise ValueError(f"layer input width {width} exceeds {Limits.MAX_LAYER_WIDTH}")
        if len(self.bias) != len(self.weights):
            raise ValueError(
                f"bias has {len(self.bias)} entries for {len(self.weights)} weight rows"
            )
        for row in self.weights:
            for w in row:
                if w != 0.0 and abs(w) < 1e-90:
                    raise ValueError("nonzero weights must be at least 1e-90 in magnitude")
        return self

    @property
    def n_in(self) -> int:
        return len(self.weights[0])

    @property
    def n_out(self) -> int:
        return len(self.weights)


_FLOAT32_MAX = 3.4028234663852886e38


def _binary32(rows: list[list[float]]) -> bool:
    for row in rows:
        for v in row:
            if not (math.isfinite(v) and abs(v) <= _FLOAT32_MAX):
                return False
            if float(struct.unpack("f", struct.pack("f", v))[0]) != v:
                return False
    return True


def _check_chain(layers: list[Layer], n_in: int, n_out: int, what: str) -> None:
    if len(layers) > Limits.MAX_LAYERS:
        raise ValueError(f"{what} has {len(layers)} layers (limit {Limits.MAX_LAYERS})")
    prev = n_in
    total = 0
    for i, layer in enumerate(layers):
        if layer.n_in != prev:
            raise ValueError(f"{what} layers[{i}] expects {layer.n_in} inputs, gets {prev}")
        prev = layer.n_out
        total += layer.n_in * layer.n_out + layer.n_out
    if prev != n_out:
        raise ValueError(f"{what} output width is {prev}, expected {n_out}")
    if total > Limits.MAX_PARAMETERS:
        raise ValueError(f"{what} has {total} parameters (limit {Limits.MAX_PARAMETERS})")


class OutputMap(Strict):
    """Output squashing exactly as the policy acts: with ``squash = tanh``,
    ``u_j = low_j + (tanh(y_j) + 1)(high_j − low_j)/2``; with ``none``, ``u_j = y_j``.
    The result is then saturated to the actuator box (as the environment clips)."""

    squash: Literal["tanh", "none"] = "none"
    low: list[FiniteFloat] | None = None
    high: list[FiniteFloat] | None = None

    @model_validator(mode="after")
    def _scale(self) -> OutputMap:
        if self.squash == "tanh":
            if self.low is None or self.high is None or len(self.low) != len(self.high):
                raise ValueError("tanh squashing needs low and high of equal length")
            for a, b in zip(self.low, self.high, strict=True):
                if not a < b:
                    raise ValueError(f"output low ({a}) must be < high ({b})")
        elif self.low is not None or self.high is not None:
            raise ValueError("low/high are only used with tanh squashing")
        return self


class MLPController(Strict):
    """A neural controller exactly as it acts."""

    kind: Literal["mlp"]
    inputs: list[InputMap] = Field(min_length=1, max_length=Limits.MAX_DIMS * 4)
    layers: list[Layer] = Field(min_length=1, max_length=Limits.MAX_LAYERS)
    output: OutputMap = Field(default_factory=OutputMap)
    controls: list[Name] = Field(min_length=1, max_length=Limits.MAX_DIMS)
    precision: Literal["float64", "float32"] = Field(
        default="float64",
        description="float64: the serialized network evaluated exactly; float32: as it executes "
        "in IEEE binary32 (the float64 normalised input rounded to float32, every layer, "
        "activation, the tanh squash and the rescale in float32, any summation order) — the "
        "checker encloses that rounding a priori; weights, biases, low and high must then be "
        "binary32 numbers",
    )

    @model_validator(mode="after")
    def _chain(self) -> MLPController:
        _check_chain(self.layers, len(self.inputs), len(self.controls), "controller")
        if self.output.squash == "tanh" and len(self.output.low or []) != len(self.controls):
            raise ValueError("output low/high need one entry per control")
        if self.precision == "float32":
            for i, layer in enumerate(self.layers):
                for what, values in (("weights", layer.weights), ("bias", [layer.bias])):
                    if not _binary32(values):
                        raise ValueError(
                            f"layers[{i}].{what} are not all binary32 numbers "
                            "(precision float32 runs these exact float32 values)"
                        )
            if not _binary32([self.output.low or [], self.output.high or []]):
                raise ValueError("output low/high are not binary32 numbers (precision float32)")
        return self


class AnalyticController(Strict):
    """A control law written as expressions (e.g. Stanley), saturated to the actuator box."""

    kind: Literal["analytic"]
    name: str = Field(default="analytic", max_length=100)
    laws: dict[Name, Annotated[str, Field(max_length=Limits.MAX_EQUATION_CHARS)]]
    parameters: dict[Name, FiniteFloat] = Field(default_factory=dict, max_length=64)


class ExternalController(Strict):
    """A controller the checker cannot see (an online optimiser such as MPC, a closed stack):
    its name, what it reads and its configuration are recorded, nothing is evaluated. Only the
    sampled mode can use it — the driver's transitions carry the closed loop — and the
    certificate names it as an assumption."""

    kind: Literal["external"]
    name: str = Field(min_length=1, max_length=100)
    description: str = Field(default="", max_length=5000)
    reads: list[Name] = Field(
        min_length=1,
        max_length=Limits.MAX_DIMS * 4,
        description="the states, disturbances and signals it reads (recorded, not used)",
    )
    controls: list[Name] = Field(min_length=1, max_length=Limits.MAX_DIMS)
    parameters: dict[Name, FiniteFloat] = Field(
        default_factory=dict, max_length=64, description="its configuration (recorded)"
    )


Controller = Annotated[
    MLPController | AnalyticController | ExternalController, Field(discriminator="kind")
]


class Barrier(Strict):
    """A C¹ network ``B`` over the domain's dimensions (all states or the observed ones)."""

    inputs: list[InputMap] = Field(min_length=1, max_length=Limits.MAX_DIMS)
    layers: list[Layer] = Field(min_length=1, max_length=Limits.MAX_LAYERS)

    @model_validator(mode="after")
    def _smooth(self) -> Barrier:
        _check_chain(self.layers, len(self.inputs), 1, "barrier")
        for i, layer in enumerate(self.layers):
            if layer.activation not in SMOOTH_ACTIVATIONS:
                raise ValueError(
                    f"layers[{i}].activation {layer.activation!r} is not C¹; barrier "
                    f"activations are {', '.join(SMOOTH_ACTIVATIONS)} (relu and abs are for controllers)"
                )
        return self


class Domain(Box):
    """The barrier's domain D: a box whose widths are finite in float64 (cell widths and the
    normalisation into network coordinates are computed from them)."""

    @model_validator(mode="after")
    def _finite_widths(self) -> Domain:
        for d, a, b in zip(self.dims, self.lo, self.hi, strict=True):
            if not math.isfinite(b - a):
                raise ValueError(
                    f"the width of {d} overflows float64 (hi − lo = inf): the cells would be "
                    "meaningless"
                )
        return self


class Grid(Strict):
    """Base grid: ``cells[i]`` equal cells along the domain's i-th dimension."""

    cells: list[Annotated[int, Field(ge=1, le=10_000_000)]] = Field(
        min_length=1, max_length=Limits.MAX_DIMS
    )

    @property
    def total(self) -> int:
        return math.prod(self.cells)

    @model_validator(mode="after")
    def _size(self) -> Grid:
        if self.total > Limits.MAX_GRID_CELLS:
            raise ValueError(
                f"grid has {self.total:,} cells; the limit is {Limits.MAX_GRID_CELLS:,}"
            )
        return self


class Condition(Strict):
    """``boundary``: L_f B > τ on {B = 0} (the paper). ``gamma``: L_f B + γB ≥ 0 on {B ≥ 0}."""

    kind: Literal["boundary", "gamma"] = "boundary"
    gamma: FiniteFloat | None = Field(default=None, gt=0)

    @model_validator(mode="after")
    def _gamma(self) -> Condition:
        if (self.kind == "gamma") != (self.gamma is not None):
            raise ValueError("gamma is required for the gamma condition and only there")
        return self


class Loop(Strict):
    """The loop being certified: continuous-time feedback, or sample-and-hold every ``dt``."""

    kind: Literal["continuous", "zero_order_hold"] = "continuous"
    dt: FiniteFloat | None = Field(default=None, gt=0, le=10)

    @model_validator(mode="after")
    def _dt(self) -> Loop:
        if (self.kind == "zero_order_hold") != (self.dt is not None):
            raise ValueError("dt is required for zero_order_hold and only there")
        return self


class SampledConstants(Strict):
    """The paper's sampled-mode constants (§V-a), all recorded in the certificate."""

    dt: FiniteFloat = Field(gt=0, le=10, description="time step of the transitions (s)")
    jacobian_step: FiniteFloat = Field(gt=0, description="δ of the Jacobian samples s + δ e_i")
    accel_bound: FiniteFloat = Field(ge=0, description="L ≥ ‖ẍ‖: f is bloated by L Δt")
    accel_bound_per_dim: list[Annotated[FiniteFloat, Field(ge=0)]] | None = Field(
        default=None,
        max_length=Limits.MAX_DIMS,
        description="L_j ≥ |ẍ_j| for each barrier dimension, in the domain's order; when given, "
        "component j of f is bloated by L_j Δt (finer than the paper's one L over ‖ẍ‖)",
    )
    second_order_bound: FiniteFloat = Field(
        ge=0, description="bound on |∂²f| used to bloat the finite-difference Jacobian"
    )
    second_order_bound_per_dim: list[Annotated[FiniteFloat, Field(ge=0)]] | None = Field(
        default=None,
        max_length=Limits.MAX_DIMS,
        description="K_j ≥ |∂²f_j| over the barrier's dimensions, one per barrier dimension in "
        "the domain's order; when given, component j's second-order terms use K_j (finer than "
        "the paper's one K)",
    )
    max_query_distance: FiniteFloat = Field(
        default=0.0, ge=0, description="a transition farther than this from its query is not used"
    )


class Mode(Strict):
    kind: Literal["interval", "sampled"] = "interval"
    sampled: SampledConstants | None = None

    @model_validator(mode="after")
    def _constants(self) -> Mode:
        if self.kind == "sampled" and self.sampled is None:
            raise ValueError("the sampled mode needs its constants (mode.sampled)")
        return self


class PointSet(Strict):
    """Recorded points over named dimensions (row-major)."""

    dims: list[Name] = Field(min_length=1, max_length=Limits.MAX_DIMS)
    points: list[list[FiniteFloat]] = Field(max_length=Limits.MAX_SAMPLES)

    @model_validator(mode="after")
    def _rows(self) -> PointSet:
        if self.points:
            check_matrix(self.points, len(self.dims), "points")
        return self


class Trajectory(Strict):
    controller: str = Field(max_length=100, description="e.g. neural, stanley, mpc")
    dims: list[Name] = Field(min_length=1, max_length=Limits.MAX_DIMS)
    points: list[list[FiniteFloat]] = Field(min_length=1, max_length=100_000)

    @model_validator(mode="after")
    def _rows(self) -> Trajectory:
        check_matrix(self.points, len(self.dims), "points")
        return self


class Samples(Strict):
    """Optional data: held-out safe rollout states, unsafe samples, recorded full states
    (hidden-state statistics), closed-loop trajectories (reports)."""

    safe_holdout: PointSet | None = None
    unsafe: PointSet | None = None
    full_states: PointSet | None = None
    trajectories: list[Trajectory] = Field(default_factory=list, max_length=1000)


JSONScalar = str | int | float | bool | None


class Claims(Strict):
    """What the trainer claims; only ever compared with the checker's own numbers."""

    epsilon: FiniteFloat | None = None
    certified_percent: FiniteFloat | None = None
    verdict: str | None = Field(default=None, max_length=100)
    notes: str = Field(default="", max_length=2000)


class Provenance(Strict):
    created_by: str = Field(default="", max_length=200)
    created_at: str = Field(default="", max_length=64)
    command: str = Field(default="", max_length=2000)
    seeds: dict[str, int] = Field(default_factory=dict, max_length=64)
    versions: dict[str, str] = Field(default_factory=dict, max_length=64)
    settings: dict[str, JSONScalar] = Field(default_factory=dict, max_length=256)


class Candidate(Strict):
    """A barrier candidate for one closed loop."""

    schema_version: Literal["abfcert/candidate/v1"] = CANDIDATE_VERSION
    name: str = Field(min_length=1, max_length=200)
    description: str = Field(default="", max_length=5000)
    system: System
    controller: Controller
    barrier: Barrier
    domain: Domain
    grid: Grid
    unsafe: list[Box] = Field(min_length=1, max_length=Limits.MAX_BOXES)
    initial: list[Box] = Field(min_length=1, max_length=Limits.MAX_BOXES)
    hidden: Box | None = None
    signals: list[Bounded] = Field(
        default_factory=list,
        max_length=Limits.MAX_DIMS * 4,
        description="observed signals the controller reads that are not in f (own intervals)",
    )
    condition: Condition = Field(default_factory=Condition)
    loop: Loop = Field(default_factory=Loop)
    mode: Mode = Field(default_factory=Mode)
    samples: Samples = Field(default_factory=Samples)
    claims: Claims = Field(default_factory=Claims)
    provenance: Provenance = Field(default_factory=Provenance)

    @model_validator(mode="after")
    def _consistent(self) -> Candidate:
        states = self.system.states
        dims = self.domain.dims
        for d in dims:
            if d not in states:
                raise ValueError(f"domain dimension {d!r} is not a state")
        if [m.source for m in self.barrier.inputs] != dims:
            raise ValueError(
                "barrier inputs must read the domain dimensions in order "
                f"({dims}), got {[m.source for m in self.barrier.inputs]}"
            )
        if len(self.grid.cells) != len(dims):
            raise ValueError(f"grid.cells needs one entry per domain dimension ({len(dims)})")
        if not self.domain.is_nonempty():
            raise ValueError("domain must have lo < hi in every dimension")
        hidden_states = [s for s in states if s not in dims]
        if hidden_states:
            if self.hidden is None or sorted(self.hidden.dims) != sorted(hidden_states):
                raise ValueError(
                    f"states {hidden_states} are not in the domain: a hidden-state box over "
                    "exactly them is required"
                )
        elif self.hidden is not None:
            raise ValueError("hidden is only for states outside the domain")
        for field_name, boxes in (("unsafe", self.unsafe), ("initial", self.initial)):
            for i, box in enumerate(boxes):
                if not box.is_nonempty():
                    raise ValueError(f"{field_name}[{i}] must be non-empty (lo < hi everywhere)")
                if not self.domain.contains_box(box):
                    raise ValueError(f"{field_name}[{i}] must lie inside the domain")
        self._check_sources()
        return self

    def _check_sources(self) -> None:
        known = set(self.system.states)
        known |= {d.name for d in self.system.disturbances}
        known |= {s.name for s in self.signals}
        controls = [c.name for c in self.system.controls]
        taken = set(self.system.states) | set(controls) | {d.name for d in self.system.disturbances}
        for s in self.signals:
            if s.name in taken or s.name in self.system.parameters:
                raise ValueError(f"signal {s.name!r} clashes with a system name")
        ctrl = self.controller
        if isinstance(ctrl, MLPController):
            for i, m in enumerate(ctrl.inputs):
                if m.source not in known:
                    raise ValueError(
                        f"controller.inputs[{i}].source {m.source!r} is not a state, "
                        "disturbance or declared signal"
                    )
            if sorted(ctrl.controls) != sorted(controls):
                raise ValueError(f"controller.controls must be the system's controls {controls}")
        elif isinstance(ctrl, ExternalController):
            for i, r in enumerate(ctrl.reads):
                if r not in known:
                    raise ValueError(
                        f"controller.reads[{i}] {r!r} is not a state, disturbance or declared signal"
                    )
            if sorted(ctrl.controls) != sorted(controls):
                raise ValueError(f"controller.controls must be the system's controls {controls}")
            if self.mode.kind != "sampled":
                raise ValueError(
                    "an external controller can only be estimated in the sampled mode (the "
                    "checker cannot bound what it cannot evaluate): set mode.kind to sampled"
                )
        else:
            if sorted(ctrl.laws) != sorted(controls):
                raise ValueError(f"controller.laws needs one law per control {controls}")

    @property
    def hidden_states(self) -> list[str]:
        return [s for s in self.system.states if s not in self.domain.dims]


__all__ = [
    "CANDIDATE_VERSION",
    "AnalyticController",
    "Barrier",
    "Bounded",
    "Candidate",
    "Claims",
    "Condition",
    "Controller",
    "Domain",
    "ExternalController",
    "Grid",
    "InputMap",
    "Layer",
    "Loop",
    "MLPController",
    "Mode",
    "OutputMap",
    "PointSet",
    "Provenance",
    "SampledConstants",
    "Samples",
    "System",
    "Trajectory",
]
