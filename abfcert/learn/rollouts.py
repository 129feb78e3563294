"""Vectorised closed-loop rollouts: the env's loop (RK4 at Δt, action and κ held per step)
for many initial states at once, through the vectorised model evaluator.

States are full states of the instance; the policy is called with the states and the
current curvature (``policy(x, κ)``; policies that do not read κ ignore it). A rollout stops
(per row) when it becomes unsafe or leaves the full-state box; ``alive[t, i]`` says whether
state ``t`` of row ``i`` was reached with the row still running.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from abfcert.learn.instance import Instance
from abfcert.learn.tracks import Tracks
from abfcert.systems.simulate import rhs, rk4_step

Policy = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Rollouts:
    states: np.ndarray  # (T + 1, N, n)
    actions: np.ndarray  # (T, N, 2)
    kappa: np.ndarray  # (T, N)
    alive: np.ndarray  # (T + 1, N) bool: the state was reached by a running rollout

    @property
    def failed(self) -> np.ndarray:
        """Rows that ended unsafe or out of the domain."""
        return ~self.alive[-1]  # type: ignore[no-any-return]


def rollout(
    instance: Instance,
    policy: Policy,
    x0: np.ndarray,
    steps: int,
    tracks: Tracks | None = None,
    kappa: Callable[[np.ndarray, int], np.ndarray] | None = None,
) -> Rollouts:
    """Roll out ``policy`` from the rows of ``x0`` for ``steps`` steps. Curvature from
    ``tracks`` (by arc length) or ``kappa(states, t)`` (e.g. worst case); default 0."""
    f = rhs(instance.model())
    n = x0.shape[0]
    xs = np.empty((steps + 1, n, instance.n_states))
    us = np.zeros((steps, n, 2))
    ks = np.zeros((steps, n))
    alive = np.zeros((steps + 1, n), dtype=bool)
    x = np.array(x0, dtype=np.float64)
    xs[0] = x
    alive[0] = instance.in_domain(x) & ~instance.unsafe(x)
    s = np.zeros(n)
    for t in range(steps):
        if tracks is not None:
            k = tracks.at(s)
        elif kappa is not None:
            k = np.asarray(kappa(x, t), dtype=np.float64)
        else:
            k = np.zeros(n)
        u = policy(x, k[:, None])
        run = alive[t]
        s = s + instance.dt * instance.arc_rate(x, k)
        nxt = rk4_step(f, x, u, k[:, None], instance.dt)
        x = np.where(run[:, None], nxt, x)
        xs[t + 1], us[t], ks[t] = x, u, k
        alive[t + 1] = run & instance.in_domain(x) & ~instance.unsafe(x)
    return Rollouts(xs, us, ks, alive)


def one_step(
    instance: Instance, policy: Policy, x: np.ndarray, kappa: float | np.ndarray
) -> np.ndarray:
    """The env's transition from each row of ``x`` under curvature ``kappa`` (held)."""
    f = rhs(instance.model())
    k = np.broadcast_to(np.asarray(kappa, dtype=np.float64), (x.shape[0],))[:, None]
    return rk4_step(f, x, policy(x, k), k, instance.dt)
