"""What the policy sees and what it is rewarded for, shared by the env, recorder and driver.

The observation is the path-error state of the other environments, ``(d_e, θ_e, v_x, v_y, r)``,
plus the curvature here and 10 m and 20 m ahead, each normalised as ``(signal - offset) /
scale``; the exported policy carries the same offsets and scales, so it acts on raw signals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abfcert.torcs.protocol import S

TARGET_SPEED = 20.0
"""The paper's TORCS speed (m/s)."""

PATH_STATES = ("d_e", "theta_e", "v_x", "v_y", "r")
"""The dynamic model's state, in the checker's column order."""

OBSERVATION: tuple[tuple[str, float, float], ...] = (
    ("d_e", 0.0, 2.0),
    ("theta_e", 0.0, 0.2),
    ("v_x", TARGET_SPEED, 5.0),
    ("v_y", 0.0, 1.0),
    ("r", 0.0, 0.5),
    ("kappa", 0.0, 0.02),
    ("kappa_10", 0.0, 0.02),
    ("kappa_20", 0.0, 0.02),
)
"""(signal, offset, scale) of each observation entry."""

OBS_NAMES = tuple(n for n, _, _ in OBSERVATION)
OBS_INDEX = np.array([S[n] for n in OBS_NAMES])
OBS_OFFSET = np.array([o for _, o, _ in OBSERVATION])
OBS_SCALE = np.array([c for _, _, c in OBSERVATION])
PATH_INDEX = np.array([S[n] for n in PATH_STATES])
FINE_INDEX = np.array([S[n + "_fine"] for n in PATH_STATES])
"""The path state 2 ms (one physics step) into the period that just ended."""
FINE_DT = 0.002

CONTROLS = ("steer", "accel")
"""Policy outputs in [-1, 1]: steer (times the car's steer lock) and accel (< 0 brakes)."""


def signals(state: np.ndarray) -> np.ndarray:
    """The raw (un-normalised) signals the policy reads, from a robot state vector."""
    return state[OBS_INDEX]


def observe(state: np.ndarray) -> np.ndarray:
    """The normalised observation (float64; the env casts to float32)."""
    return (state[OBS_INDEX] - OBS_OFFSET) / OBS_SCALE


def commands(action: np.ndarray) -> tuple[float, float, float]:
    """(steer, throttle, brake) from a policy action (clipped to [-1, 1])."""
    steer = float(np.clip(action[0], -1.0, 1.0))
    accel = float(np.clip(action[1], -1.0, 1.0))
    return steer, max(accel, 0.0), max(-accel, 0.0)


@dataclass(frozen=True)
class Reward:
    """Per-step cost ``w_d|d_e| + w_θ|θ_e| + w_v|v_x - v*| + w_Δ‖a_t - a_{t-1}‖₁``, capped at
    ``cap`` and scaled to ``r = -cost / cap`` in [-1, 0]. No progress term. Leaving the track
    costs ``1 / (1 - gamma)`` (staying at the cap forever), so ending an episode early never
    pays."""

    w_d: float = 1.0
    w_theta: float = 2.0
    w_v: float = 0.2
    w_rate: float = 1.0
    cap: float = 5.0
    gamma: float = 0.99
    target_speed: float = TARGET_SPEED

    def step(self, state: np.ndarray, action: np.ndarray, previous: np.ndarray) -> float:
        cost = (
            self.w_d * abs(state[S["d_e"]])
            + self.w_theta * abs(state[S["theta_e"]])
            + self.w_v * abs(state[S["v_x"]] - self.target_speed)
            + self.w_rate * float(np.abs(action - previous).sum())
        )
        return -min(cost, self.cap) / self.cap

    @property
    def crash(self) -> float:
        return -1.0 / (1.0 - self.gamma)
