"""Drive a policy around the track and summarise the laps (no torch needed).

A lap counts as completed when the car covers one track length (``dist_raced`` grows by
``track_length``) without leaving the track or dropping out. Reported per run: mean and
max ``|d_e|``, mean ``|θ_e|``, mean ``|v_x - 20|``, the completion rate, damage, and the
mean steering change per step (chatter).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from abfcert.errors import InputError
from abfcert.torcs import protocol as P
from abfcert.torcs.bridge import Session, Timeouts
from abfcert.torcs.observe import TARGET_SPEED, commands
from abfcert.torcs.policy import MlpPolicy
from abfcert.torcs.race import Race

S = P.S
Actor = Callable[[np.ndarray], np.ndarray]
"""A robot state vector (:data:`protocol.STATE_FIELDS`) -> action in [-1, 1]²."""


def policy_actor(policy: MlpPolicy) -> Actor:
    """The policy acting on the signals it names, read from the robot's state vector."""
    unknown = [s for s in policy.sources if s not in S]
    if unknown:
        raise InputError(
            f"the policy reads signals TORCS does not provide: {unknown}", field="controller.inputs"
        )
    index = np.array([S[s] for s in policy.sources])
    return lambda state: policy.act(state[index])


@dataclass(frozen=True)
class LapRun:
    """One run from a grid start, for up to ``laps`` laps."""

    start: float
    laps_attempted: int
    laps_completed: int
    steps: int
    mean_abs_d_e: float
    max_abs_d_e: float
    mean_abs_theta_e: float
    mean_abs_speed_error: float
    mean_speed: float
    damage: float
    mean_abs_steer_change: float
    ended: str


def drive_laps(
    actor: Actor,
    *,
    track: str = "g-track-1",
    start: float = 100.0,
    laps: int = 1,
    timeouts: Timeouts | None = None,
) -> LapRun:
    """Run ``actor`` from the grid position ``start`` until ``laps`` laps or an exit."""
    with Session(Race(track=track, distance_to_start=start), timeouts=timeouts) as s:
        x = s.state
        length = float(x[S["track_length"]])
        d0 = float(x[S["dist_raced"]])
        limit = int(laps * length / TARGET_SPEED / 0.02 * 2.0) + 500
        rows, steers = [], []
        ended = "laps"
        for _ in range(limit):
            a = actor(x)
            steers.append(float(a[0]))
            x = s.step(*commands(a))
            rows.append(x[[S["d_e"], S["theta_e"], S["v_x"]]])
            if abs(x[S["d_e"]]) > x[S["width"]] / 2:
                ended = "off_track"
                break
            if int(x[S["car_state"]]) & P.CAR_STATE_OUT:
                ended = "out"
                break
            if x[S["dist_raced"]] - d0 >= laps * length:
                break
        else:
            ended = "too_slow"
        done = int(max(0.0, (x[S["dist_raced"]] - d0)) // length)
        r = np.abs(np.array(rows))
        return LapRun(
            start=start,
            laps_attempted=laps,
            laps_completed=min(done, laps),
            steps=len(rows),
            mean_abs_d_e=float(r[:, 0].mean()),
            max_abs_d_e=float(r[:, 0].max()),
            mean_abs_theta_e=float(r[:, 1].mean()),
            mean_abs_speed_error=float(np.abs(np.array(rows)[:, 2] - TARGET_SPEED).mean()),
            mean_speed=float(np.array(rows)[:, 2].mean()),
            damage=float(x[S["damage"]]),
            mean_abs_steer_change=float(np.abs(np.diff(steers)).mean()) if len(steers) > 1 else 0.0,
            ended=ended,
        )


def summarise(runs: Sequence[LapRun]) -> dict[str, object]:
    """Aggregate lap statistics over runs (step-weighted means)."""
    steps = np.array([r.steps for r in runs], dtype=float)
    w = steps / steps.sum()
    attempted = sum(r.laps_attempted for r in runs)
    completed = sum(r.laps_completed for r in runs)
    return {
        "runs": len(runs),
        "laps_attempted": attempted,
        "laps_completed": completed,
        "lap_completion_rate": completed / attempted if attempted else 0.0,
        "mean_abs_d_e_m": float(np.dot(w, [r.mean_abs_d_e for r in runs])),
        "max_abs_d_e_m": max(r.max_abs_d_e for r in runs),
        "mean_abs_theta_e_rad": float(np.dot(w, [r.mean_abs_theta_e for r in runs])),
        "mean_abs_speed_error_mps": float(np.dot(w, [r.mean_abs_speed_error for r in runs])),
        "mean_speed_mps": float(np.dot(w, [r.mean_speed for r in runs])),
        "mean_damage": float(np.mean([r.damage for r in runs])),
        "max_damage": max(r.damage for r in runs),
        "mean_abs_steer_change": float(np.dot(w, [r.mean_abs_steer_change for r in runs])),
        "per_run": [asdict(r) for r in runs],
    }
