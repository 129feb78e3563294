"""``abfcert/KinematicPathTracking-v0``: the kinematic closed loop as a gymnasium environment.

State ``(d_e, θ_e, v)`` of :func:`abfcert.systems.models.kinematic_bicycle` (the equations the
checker bounds), one step = one RK4 step of 0.01 s with the action and the curvature held.
Observation ``(d_e, θ_e, v − 30)`` (float32; κ is not observed). Action ``(a, δ)`` in the
actuator box, clipped as the certificate's saturation assumes. Curvature follows a random
piecewise-constant profile κ(s) inside the instance's κ interval, ``s`` advancing by
``ṡ = v cos θ_e / (1 − κ d_e)``.

Reward per step: ``alive − w_d|d_e| − w_θ|θ_e| − w_v|v − 30| − w_rate(|Δa|/Δa_max + |Δδ|/Δδ_max)``
with ``Δ`` the change from the previous action (a rate penalty: chatter loosens every bound),
and ``−crash`` on termination. No progress term: it would drive the speed to its cap.
Episodes terminate at ``|d_e| ≥ 2.5`` or on leaving the domain; they are truncated at
``max_steps``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from abfcert.learn.dynamics import rk4_scalar, scalar_rhs
from abfcert.learn.instance import KINEMATIC, Instance
from abfcert.learn.tracks import Tracks, random_tracks

ENV_ID = "abfcert/KinematicPathTracking-v0"


@dataclass(frozen=True)
class Reward:
    alive: float = 1.0
    w_d: float = 0.3
    w_theta: float = 0.5
    w_v: float = 0.3
    w_rate: float = 2.0
    crash: float = 100.0

    def step(self, x: np.ndarray, du: np.ndarray, span: np.ndarray, target: float) -> float:
        cost = self.w_d * abs(x[0]) + self.w_theta * abs(x[1]) + self.w_v * abs(x[2] - target)
        cost += self.w_rate * float(np.sum(np.abs(du) / span))
        return self.alive - cost


def observe(x: np.ndarray, target: float) -> np.ndarray:
    """The policy's view of a state: ``(d_e, θ_e, v − v_target)``."""
    return np.array([x[0], x[1], x[2] - target], dtype=np.float32)


class KinematicPathTrackingEnv(gym.Env[np.ndarray, np.ndarray]):
    """Path tracking at 30 m/s on random tracks, kinematic bicycle in Frenet coordinates."""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(
        self,
        *,
        instance: Instance = KINEMATIC,
        init_low: tuple[float, float, float] = (-1.5, -0.3, 25.0),
        init_high: tuple[float, float, float] = (1.5, 0.3, 35.0),
        max_steps: int = 500,
        reward: Reward | None = None,
    ) -> None:
        self.instance = instance
        self.init_low = np.array(init_low, dtype=np.float64)
        self.init_high = np.array(init_high, dtype=np.float64)
        self.max_steps = int(max_steps)
        self.reward = reward or Reward()
        self._f = scalar_rhs(instance.model())
        self._low = instance.action_low
        self._high = instance.action_high
        self._span = self._high - self._low
        big = np.array([10.0, np.pi, 20.0], dtype=np.float32)
        self.observation_space = gym.spaces.Box(-big, big, dtype=np.float32)
        self.action_space = gym.spaces.Box(
            self._low.astype(np.float32), self._high.astype(np.float32), dtype=np.float32
        )
        self._x = np.zeros(3)
        self._s = 0.0
        self._t = 0
        self._prev: np.ndarray | None = None
        self._track: Tracks | None = None

    @property
    def state(self) -> np.ndarray:
        return self._x.copy()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Options: ``state`` (start there), ``kappa`` (a constant curvature instead of a
        random track)."""
        super().reset(seed=seed)
        opts = options or {}
        if "state" in opts:
            self._x = np.array(opts["state"], dtype=np.float64).reshape(3)
        else:
            self._x = self.np_random.uniform(self.init_low, self.init_high)
        if "kappa" in opts:
            k = float(opts["kappa"])
            self._track = Tracks(np.array([[np.inf]]), np.array([[k]]))
        else:
            self._track = random_tracks(self.np_random, 1, self.instance.kappa)
        self._s, self._t, self._prev = 0.0, 0, None
        return observe(self._x, self.instance.target_speed), {"kappa": self._kappa()}

    def _kappa(self) -> float:
        assert self._track is not None
        return float(self._track.at(np.array([self._s]))[0])

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        u = np.clip(np.asarray(action, dtype=np.float64).reshape(2), self._low, self._high)
        k = self._kappa()
        x = self._x
        self._s += self.instance.dt * x[2] * np.cos(x[1]) / (1.0 - k * x[0])
        self._x = np.array(rk4_scalar(self._f, list(x), list(u), [k], self.instance.dt))
        self._t += 1
        du = np.zeros(2) if self._prev is None else u - self._prev
        self._prev = u
        inst = self.instance
        terminated = bool(inst.unsafe(self._x) or not inst.in_domain(self._x))
        r = self.reward.step(self._x, du, self._span, inst.target_speed)
        if terminated:
            r -= self.reward.crash
        truncated = self._t >= self.max_steps and not terminated
        info = {"kappa": k, "state": self._x.copy()}
        return observe(self._x, inst.target_speed), float(r), terminated, truncated, info


def register() -> None:
    """Register :data:`ENV_ID` with gymnasium (idempotent)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point=KinematicPathTrackingEnv)


register()
