"""Path tracking as gymnasium environments, one per instance:

* ``abfcert/KinematicPathTracking-v0`` — state ``(d_e, θ_e, v)`` of
  :func:`abfcert.systems.models.kinematic_bicycle`, observation ``(d_e, θ_e, v − 30)``
  (κ is not observed);
* ``abfcert/DynamicPathTracking-v0`` — state ``(d_e, θ_e, v_x, v_y, r)`` of
  :func:`abfcert.systems.models.dynamic_bicycle`, observation
  ``(d_e, θ_e, v_x − 10, v_y, r, κ)`` with κ the curvature the next step will use.

Both step the instance's own equations (the ones the checker bounds): one step = one RK4 step
of 0.01 s with the action and the curvature held. Observations are float32. The action
``(a, δ)`` is clipped to the actuator box, as the certificate's saturation assumes. Curvature
follows a random piecewise-constant profile κ(s) inside the instance's κ interval, ``s``
advancing by the projection speed ṡ (:meth:`Instance.arc_rate`).

Reward per step: ``alive − w_d|d_e| − w_θ|θ_e| − w_v|v − v_target| − w_rate(|Δa|/Δa_max +
|Δδ|/Δδ_max)`` with ``Δ`` the change from the previous action (a rate penalty: chatter loosens
every bound), and ``−crash`` on termination (the same reward for both models, the speed being ``v`` or
``v_x``). No progress term: it would drive the speed to its
cap. Episodes terminate off the road (``|d_e| ≥ 2.5``) or outside the instance's full-state
box; they are truncated at ``max_steps``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from abfcert.learn.dynamics import rk4_scalar, scalar_rhs
from abfcert.learn.instance import DYNAMIC, KAPPA, KINEMATIC, Instance
from abfcert.learn.tracks import Tracks, random_tracks

ENV_ID = "abfcert/KinematicPathTracking-v0"
DYNAMIC_ENV_ID = "abfcert/DynamicPathTracking-v0"
ENV_IDS = {"kinematic": ENV_ID, "dynamic": DYNAMIC_ENV_ID, "dynamic5": DYNAMIC_ENV_ID}


@dataclass(frozen=True)
class Reward:
    alive: float = 1.0
    w_d: float = 0.3
    w_theta: float = 0.5
    w_v: float = 0.3
    w_rate: float = 2.0
    crash: float = 100.0

    def step(self, x: np.ndarray, du: np.ndarray, span: np.ndarray, target: float) -> float:
        """The reward of reaching ``x`` (speed in column 2) after an action change ``du``."""
        cost = self.w_d * abs(x[0]) + self.w_theta * abs(x[1]) + self.w_v * abs(x[2] - target)
        cost += self.w_rate * float(np.sum(np.abs(du) / span))
        return self.alive - cost


def observe(x: np.ndarray, target: float) -> np.ndarray:
    """The kinematic policy's view of a state: ``(d_e, θ_e, v − v_target)``."""
    return np.array([x[0], x[1], x[2] - target], dtype=np.float32)


def policy_observation(instance: Instance, x: Sequence[float], kappa: float) -> np.ndarray:
    """The policy's inputs for a state and the current curvature, minus their offsets."""
    if instance.policy_inputs == instance.states == KINEMATIC.states:
        return observe(np.asarray(x), instance.target_speed)
    values = [kappa if s == KAPPA else x[instance.states.index(s)] for s in instance.policy_inputs]
    off = instance.policy_offsets()
    return np.array([v - o for v, o in zip(values, off, strict=True)], dtype=np.float32)


def _observation_bound(instance: Instance) -> np.ndarray:
    """A generous box for the observation space (float32)."""
    if instance.policy_inputs == KINEMATIC.policy_inputs:
        return np.array([10.0, np.pi, 20.0], dtype=np.float32)
    size = {"d_e": 10.0, "theta_e": np.pi, "v_y": 50.0, "r": 20.0, KAPPA: 1.0}
    return np.array([size.get(s, 20.0) for s in instance.policy_inputs], dtype=np.float32)


class PathTrackingEnv(gym.Env[np.ndarray, np.ndarray]):
    """Path tracking on random tracks, the instance's model in Frenet coordinates."""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(
        self,
        *,
        instance: Instance,
        init_low: Sequence[float],
        init_high: Sequence[float],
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
        big = _observation_bound(instance)
        self.observation_space = gym.spaces.Box(-big, big, dtype=np.float32)
        self.action_space = gym.spaces.Box(
            self._low.astype(np.float32), self._high.astype(np.float32), dtype=np.float32
        )
        self._n = instance.n_states
        self._v_y = instance.states.index("v_y") if "v_y" in instance.states else None
        self._x = np.zeros(self._n)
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
            self._x = np.array(opts["state"], dtype=np.float64).reshape(self._n)
        else:
            self._x = self.np_random.uniform(self.init_low, self.init_high)
        if "kappa" in opts:
            k = float(opts["kappa"])
            self._track = Tracks(np.array([[np.inf]]), np.array([[k]]))
        else:
            self._track = random_tracks(self.np_random, 1, self.instance.kappa)
        self._s, self._t, self._prev = 0.0, 0, None
        k = self._kappa()
        return policy_observation(self.instance, self._x, k), {"kappa": k}

    def _kappa(self) -> float:
        assert self._track is not None
        return float(self._track.at(np.array([self._s]))[0])

    def _advance_arc(self, x: np.ndarray, k: float) -> None:
        dt = self.instance.dt
        if self._v_y is None:
            self._s += dt * x[2] * np.cos(x[1]) / (1.0 - k * x[0])
        else:
            v_x, v_y = x[self.instance.speed_column], x[self._v_y]
            self._s += dt * (v_x * np.cos(x[1]) - v_y * np.sin(x[1])) / (1.0 - k * x[0])

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        u = np.clip(np.asarray(action, dtype=np.float64).reshape(2), self._low, self._high)
        k = self._kappa()
        x = self._x
        self._advance_arc(x, k)
        self._x = np.array(rk4_scalar(self._f, list(x), list(u), [k], self.instance.dt))
        self._t += 1
        du = np.zeros(2) if self._prev is None else u - self._prev
        self._prev = u
        inst = self.instance
        terminated = bool(inst.unsafe(self._x) or not inst.in_domain(self._x))
        x_r = self._x if self._n == 3 else self._x[[0, 1, inst.speed_column]]
        r = self.reward.step(x_r, du, self._span, inst.target_speed)
        if terminated:
            r -= self.reward.crash
        truncated = self._t >= self.max_steps and not terminated
        info = {"kappa": k, "state": self._x.copy()}
        return (
            policy_observation(inst, self._x, self._kappa()),
            float(r),
            terminated,
            truncated,
            info,
        )


class KinematicPathTrackingEnv(PathTrackingEnv):
    """Path tracking at 30 m/s, kinematic bicycle (:data:`ENV_ID`)."""

    def __init__(
        self,
        *,
        instance: Instance = KINEMATIC,
        init_low: tuple[float, ...] = (-1.5, -0.3, 25.0),
        init_high: tuple[float, ...] = (1.5, 0.3, 35.0),
        max_steps: int = 500,
        reward: Reward | None = None,
    ) -> None:
        super().__init__(
            instance=instance,
            init_low=init_low,
            init_high=init_high,
            max_steps=max_steps,
            reward=reward,
        )


class DynamicPathTrackingEnv(PathTrackingEnv):
    """Path tracking at 10 m/s, dynamic bicycle with lateral slip (:data:`DYNAMIC_ENV_ID`)."""

    def __init__(
        self,
        *,
        instance: Instance = DYNAMIC,
        init_low: tuple[float, ...] = (-1.5, -0.3, 8.0, -0.3, -0.15),
        init_high: tuple[float, ...] = (1.5, 0.3, 12.0, 0.3, 0.15),
        max_steps: int = 500,
        reward: Reward | None = None,
    ) -> None:
        super().__init__(
            instance=instance,
            init_low=init_low,
            init_high=init_high,
            max_steps=max_steps,
            reward=reward,
        )


def make_env(instance: Instance, **kwargs: Any) -> PathTrackingEnv:
    """The environment of an instance."""
    dynamic = instance.model_name == "dynamic_bicycle"
    cls = DynamicPathTrackingEnv if dynamic else KinematicPathTrackingEnv
    return cls(instance=instance, **kwargs)


def register() -> None:
    """Register both environments with gymnasium (idempotent)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point=KinematicPathTrackingEnv)
    if DYNAMIC_ENV_ID not in gym.registry:
        gym.register(id=DYNAMIC_ENV_ID, entry_point=DynamicPathTrackingEnv)


register()
