"""The evaluation file written by ``abfcert evaluate``: closed-loop statistics of several
controllers on one candidate's instance (paper Figs. 4 and 5a). Simulation, not proof: every
number here is an estimate from the recorded initial states and curvature profiles.

Optional, bounded drawing data (what ``abfcert report --evaluation`` draws; files written
before they existed still load): per controller a few sample trajectories projected on the
barrier's dimensions (at most :attr:`Limits.MAX_EVALUATION_SAMPLES`, each downsampled to at
most :attr:`Limits.MAX_EVALUATION_POINTS` points, tagged with their curvature mode), the
tracking trace on the evaluation path (at most :attr:`Limits.MAX_TRACE_POINTS` points), and
the reference state at which the report slices the barrier.
"""

from __future__ import annotations

from typing import Final, Literal

from pydantic import Field, model_validator

from abfcert.schema.common import FiniteFloat, Limits, Name, Strict

EVALUATION_VERSION: Final = "abfcert/evaluation/v1"


class Rate(Strict):
    """``count`` of ``n`` trajectories, with the Wilson score 95 % interval of the share."""

    count: int = Field(ge=0)
    n: int = Field(ge=0)
    share: FiniteFloat = Field(ge=0, le=1)
    ci_low: FiniteFloat = Field(ge=0, le=1)
    ci_high: FiniteFloat = Field(ge=0, le=1)


class Scenario(Strict):
    """One curvature mode: ``random`` (piecewise-constant random tracks) or ``worst`` (at every
    step the extreme κ that makes B smallest after the step, a greedy adversary)."""

    kappa: Literal["random", "worst"]
    escaped: Rate = Field(description="trajectories with B < 0 at some step (left {B ≥ 0})")
    unsafe: Rate = Field(description="trajectories that reached the unsafe set")
    left_domain: Rate = Field(description="trajectories that left the full-state box")


class Tracking(Strict):
    """Errors along the fixed evaluation path (mean and max over the run)."""

    mean_abs_d_e: FiniteFloat
    max_abs_d_e: FiniteFloat
    mean_abs_theta_e: FiniteFloat
    max_abs_theta_e: FiniteFloat
    mean_abs_dv: FiniteFloat
    max_abs_dv: FiniteFloat
    failed: bool


class SolveTimes(Strict):
    """Wall time of one control decision for one state (s); vectorised controllers report the
    batch time divided by the batch size."""

    calls: int = Field(ge=0)
    median: FiniteFloat
    p95: FiniteFloat
    max: FiniteFloat
    failures: int = Field(default=0, ge=0, description="solver calls that did not succeed")


Point = list[FiniteFloat]


class SampleTrajectory(Strict):
    """One simulated trajectory, projected on the barrier's dimensions (``Evaluation.
    barrier_dims``, in that order), downsampled in time (first and last state kept; the last
    is the state that ended the rollout, if one did)."""

    kappa: Literal["random", "worst"]
    points: list[Point] = Field(min_length=1, max_length=Limits.MAX_EVALUATION_POINTS)
    escaped: bool = Field(description="the full trajectory left {B ≥ 0} (or the domain)")
    steps: int = Field(ge=0, description="simulated steps before downsampling")

    @model_validator(mode="after")
    def _rectangular(self) -> SampleTrajectory:
        width = len(self.points[0])
        if not 1 <= width <= Limits.MAX_DIMS:
            raise ValueError(f"points need 1 to {Limits.MAX_DIMS} coordinates, got {width}")
        for i, p in enumerate(self.points):
            if len(p) != width:
                raise ValueError(f"points[{i}] has {len(p)} coordinates, expected {width}")
        return self


class TrackingTrace(Strict):
    """The tracking run on the evaluation path, downsampled: time (s) and the errors d_e (m),
    θ_e (rad) and v − v* (m/s) at those times."""

    t: list[FiniteFloat] = Field(min_length=1, max_length=Limits.MAX_TRACE_POINTS)
    d_e: list[FiniteFloat] = Field(min_length=1, max_length=Limits.MAX_TRACE_POINTS)
    theta_e: list[FiniteFloat] = Field(min_length=1, max_length=Limits.MAX_TRACE_POINTS)
    dv: list[FiniteFloat] = Field(min_length=1, max_length=Limits.MAX_TRACE_POINTS)

    @model_validator(mode="after")
    def _aligned(self) -> TrackingTrace:
        n = len(self.t)
        if not len(self.d_e) == len(self.theta_e) == len(self.dv) == n:
            raise ValueError(
                f"t, d_e, theta_e and dv need one entry per time (got {n}, {len(self.d_e)}, "
                f"{len(self.theta_e)}, {len(self.dv)})"
            )
        if any(b < a for a, b in zip(self.t, self.t[1:], strict=False)):
            raise ValueError("t must not decrease")
        return self


class ControllerResult(Strict):
    name: str = Field(max_length=100)
    description: str = Field(default="", max_length=2000)
    scenarios: list[Scenario] = Field(min_length=1, max_length=2)
    tracking: Tracking
    solve_times: SolveTimes
    samples: list[SampleTrajectory] | None = Field(
        default=None,
        max_length=Limits.MAX_EVALUATION_SAMPLES,
        description="a few of the trajectories (for figures; absent in older files)",
    )
    trace: TrackingTrace | None = Field(
        default=None, description="the tracking run (for figures; absent in older files)"
    )


class EvaluationPath(Strict):
    """The fixed path: curvature ``kappa[i]`` up to arc length ``breaks[i]`` (m), the last one
    continuing, from the initial state ``x0``."""

    breaks: list[FiniteFloat] = Field(min_length=1, max_length=1000)
    kappa: list[FiniteFloat] = Field(min_length=1, max_length=1000)
    x0: list[FiniteFloat] = Field(min_length=1, max_length=Limits.MAX_DIMS)


class Evaluation(Strict):
    schema_version: Literal["abfcert/evaluation/v1"] = EVALUATION_VERSION
    candidate_name: str = Field(max_length=200)
    candidate_sha256: str = Field(pattern=r"^[0-9a-f]{64}$")
    system: str = Field(max_length=100)
    states: list[Name] = Field(min_length=1, max_length=Limits.MAX_DIMS)
    barrier_dims: list[Name] = Field(min_length=1, max_length=Limits.MAX_DIMS)
    n_trajectories: int = Field(ge=1)
    seconds: FiniteFloat = Field(gt=0)
    dt: FiniteFloat = Field(gt=0)
    seed: int
    initial_states: str = Field(
        max_length=500, description="how the initial states were drawn (inside {B ≥ 0})"
    )
    path: EvaluationPath
    controllers: list[ControllerResult] = Field(min_length=1, max_length=16)
    wall_seconds: FiniteFloat = Field(ge=0)
    versions: dict[str, str] = Field(default_factory=dict, max_length=64)
    reference: list[FiniteFloat] | None = Field(
        default=None,
        max_length=Limits.MAX_DIMS,
        description="the reference state (one value per state: on the path at the target "
        "speed); figures slice the barrier there (absent in older files)",
    )

    @model_validator(mode="after")
    def _shapes(self) -> Evaluation:
        if self.reference is not None and len(self.reference) != len(self.states):
            raise ValueError(
                f"reference needs one value per state ({len(self.states)}), got "
                f"{len(self.reference)}"
            )
        if len(self.path.x0) != len(self.states):
            raise ValueError(
                f"path.x0 needs one value per state ({len(self.states)}), got {len(self.path.x0)}"
            )
        missing = [d for d in self.barrier_dims if d not in self.states]
        if missing:
            raise ValueError(f"barrier_dims {missing} are not among the states")
        width = len(self.barrier_dims)
        for c in self.controllers:
            for k, t in enumerate(c.samples or []):
                if len(t.points[0]) != width:
                    raise ValueError(
                        f"controller {c.name!r} samples[{k}]: points need {width} coordinates "
                        "(one per barrier dimension)"
                    )
        if len({c.name for c in self.controllers}) != len(self.controllers):
            raise ValueError("controller names must be distinct")
        return self


__all__ = [
    "EVALUATION_VERSION",
    "ControllerResult",
    "Evaluation",
    "EvaluationPath",
    "Rate",
    "SampleTrajectory",
    "Scenario",
    "SolveTimes",
    "Tracking",
    "TrackingTrace",
]
