"""The evaluation file written by ``abfcert evaluate``: closed-loop statistics of several
controllers on one candidate's instance (paper Figs. 4 and 5a). Simulation, not proof: every
number here is an estimate from the recorded initial states and curvature profiles.
"""

from __future__ import annotations

from typing import Final, Literal

from pydantic import Field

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


class ControllerResult(Strict):
    name: str = Field(max_length=100)
    description: str = Field(default="", max_length=2000)
    scenarios: list[Scenario] = Field(min_length=1, max_length=2)
    tracking: Tracking
    solve_times: SolveTimes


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


__all__ = [
    "EVALUATION_VERSION",
    "ControllerResult",
    "Evaluation",
    "EvaluationPath",
    "Rate",
    "Scenario",
    "SolveTimes",
    "Tracking",
]
