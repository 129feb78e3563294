"""The fixed kinematic instance (issue 4): one place that says what is being certified.

Kinematic bicycle, L = 2.9 m; domain d_e ∈ [−3, 3] m, θ_e ∈ [−1, 1] rad, v ∈ [24, 36] m/s on a
150 × 150 × 33 grid; κ ∈ [−0.01, 0.01] 1/m a disturbance the policy does not observe; controls
a ∈ [−3, 3] m/s², δ ∈ [−0.5, 0.5] rad; unsafe |d_e| ≥ 2.5 m; initial set
[−1, 1] × [−0.2, 0.2] × [28, 32]; target speed 30 m/s; RK4 at 0.01 s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from abfcert.systems.models import ModelSpec, get_model

STATES = ("d_e", "theta_e", "v")
CONTROLS = ("a", "delta")


@dataclass(frozen=True)
class Instance:
    """Everything fixed about the certified closed loop (changing it changes the problem)."""

    wheelbase: float = 2.9
    domain_lo: tuple[float, float, float] = (-3.0, -1.0, 24.0)
    domain_hi: tuple[float, float, float] = (3.0, 1.0, 36.0)
    grid: tuple[int, int, int] = (150, 150, 33)
    kappa: tuple[float, float] = (-0.01, 0.01)
    accel: tuple[float, float] = (-3.0, 3.0)
    steer: tuple[float, float] = (-0.5, 0.5)
    unsafe_d: float = 2.5
    initial_lo: tuple[float, float, float] = (-1.0, -0.2, 28.0)
    initial_hi: tuple[float, float, float] = (1.0, 0.2, 32.0)
    target_speed: float = 30.0
    dt: float = 0.01
    train_speed: tuple[float, float] = (25.0, 35.0)

    def model(self) -> ModelSpec:
        return get_model("kinematic_bicycle", {"L": self.wheelbase})

    @property
    def action_low(self) -> np.ndarray:
        """Action vector order is the model's control order ``(a, delta)``."""
        return np.array([self.accel[0], self.steer[0]])

    @property
    def action_high(self) -> np.ndarray:
        return np.array([self.accel[1], self.steer[1]])

    @property
    def lo(self) -> np.ndarray:
        return np.array(self.domain_lo)

    @property
    def hi(self) -> np.ndarray:
        return np.array(self.domain_hi)

    def in_domain(self, x: np.ndarray) -> np.ndarray:
        """Rows of ``x`` inside the closed domain."""
        return np.all((x >= self.lo) & (x <= self.hi), axis=-1)  # type: ignore[no-any-return]

    def unsafe(self, x: np.ndarray) -> np.ndarray:
        """Rows with ``|d_e| ≥ 2.5`` (the two unsafe boxes)."""
        return np.abs(x[..., 0]) >= self.unsafe_d  # type: ignore[no-any-return]

    def system_block(self) -> dict[str, Any]:
        """The candidate's system: the exact built-in equations and parameters, embedded."""
        m = self.model()
        return {
            "model": m.name,
            "states": list(m.states),
            "controls": [
                {"name": "a", "lo": self.accel[0], "hi": self.accel[1], "unit": "m/s^2"},
                {"name": "delta", "lo": self.steer[0], "hi": self.steer[1], "unit": "rad"},
            ],
            "disturbances": [
                {
                    "name": "kappa",
                    "lo": self.kappa[0],
                    "hi": self.kappa[1],
                    "unit": "1/m",
                    "description": "path curvature (not observed by the policy)",
                }
            ],
            "parameters": dict(m.parameters),
            "equations": dict(m.equations),
            "units": {"d_e": "m", "theta_e": "rad", "v": "m/s"},
        }

    def sets_block(self) -> dict[str, Any]:
        """Domain, grid, unsafe and initial boxes of the candidate."""
        d_lo, d_hi = self.domain_lo[0], self.domain_hi[0]
        return {
            "domain": {
                "dims": list(STATES),
                "lo": list(self.domain_lo),
                "hi": list(self.domain_hi),
            },
            "grid": {"cells": list(self.grid)},
            "unsafe": [
                {"dims": ["d_e"], "lo": [self.unsafe_d], "hi": [d_hi]},
                {"dims": ["d_e"], "lo": [d_lo], "hi": [-self.unsafe_d]},
            ],
            "initial": [
                {"dims": list(STATES), "lo": list(self.initial_lo), "hi": list(self.initial_hi)}
            ],
        }


KINEMATIC = Instance()
