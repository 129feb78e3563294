"""Simulating the sample-and-hold loop a monitor covers (for tests, benchmarks and example
traces — a picture of the model, never a proof).

At each sampling instant the controller reads the state, the disturbance and the signals and
its output is clipped to the actuator box and held for Δt; in between, RK4 sub-steps integrate
``ẋ = f(x, u, w)`` with the disturbance chosen afresh at every sub-step by a
:data:`Disturbance` rule (random, constant, or adversarial). Hidden states are not supported
(a monitor assumes they stay in H; a simulation would have to model them).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from abfcert.check.problem import Problem
from abfcert.interval.rounding import F64

Disturbance = Callable[[int, F64, F64 | None], F64]
"""``rule(substep, states, held controls) → disturbances`` (rows aligned with the states); the
controls are ``None`` for the value the controller reads at a sampling instant."""


@dataclass(frozen=True)
class Simulation:
    """States at the sampling instants ``(m, steps + 1, d)`` and at every sub-step
    ``(m, steps·substeps + 1, d)`` (the path between samples)."""

    samples: F64
    path: F64


def _rhs(p: Problem, x: F64, u: F64, w: F64) -> F64:
    cols = [x[:, i] for i in range(x.shape[1])] + [u[:, j] for j in range(u.shape[1])]
    cols += [w[:, j] for j in range(w.shape[1])]
    return np.stack(p.f.evaluate_point(cols), axis=1)


def held_control(p: Problem, x: F64, w: F64) -> F64:
    """``clip(π(x, w, s), U)`` with the signals at their interval's midpoint."""
    var = np.tile(0.5 * (p.var_lo + p.var_hi), (x.shape[0], 1))
    var[:, : x.shape[1]] = x
    for k, c in enumerate(p.disturbance_columns):
        var[:, c] = w[:, k]
    u = p.policy.points(var)
    return np.asarray(np.clip(u, p.control_lo, p.control_hi), dtype=np.float64)


def simulate(
    p: Problem, x0: F64, steps: int, dt: float, rule: Disturbance, *, substeps: int = 10
) -> Simulation:
    """Run the loop from the rows of ``x0`` (over the domain dimensions, in their order) for
    ``steps`` periods."""
    if p.hidden:
        raise ValueError("simulation of hidden states is not supported")
    order = [p.states.index(d) for d in p.dims]
    x = np.empty_like(np.asarray(x0, dtype=np.float64))
    x[:, order] = x0
    samples = [x.copy()]
    path = [x.copy()]
    h = dt / substeps
    k = 0
    for _ in range(steps):
        u = held_control(p, x, rule(k, x, None))
        for _ in range(substeps):
            w = rule(k, x, u)
            k1 = _rhs(p, x, u, w)
            k2 = _rhs(p, x + 0.5 * h * k1, u, w)
            k3 = _rhs(p, x + 0.5 * h * k2, u, w)
            k4 = _rhs(p, x + h * k3, u, w)
            x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            path.append(x.copy())
            k += 1
        samples.append(x.copy())
    s = np.stack(samples, axis=1)[:, :, order]
    q = np.stack(path, axis=1)[:, :, order]
    return Simulation(s, q)


def random_rule(p: Problem, seed: int) -> Disturbance:
    """Disturbances uniform in W, independently at every sub-step."""
    rng = np.random.default_rng(seed)
    cols = list(p.disturbance_columns)
    lo, hi = p.var_lo[cols], p.var_hi[cols]

    def rule(k: int, x: F64, u: F64 | None) -> F64:
        return rng.uniform(lo, hi, size=(x.shape[0], len(cols)))

    return rule


def corner_rule(p: Problem, corner: F64) -> Disturbance:
    """A fixed disturbance per trajectory (rows of ``corner`` in [0, 1]: 0 → lo, 1 → hi)."""
    cols = list(p.disturbance_columns)
    lo, hi = p.var_lo[cols], p.var_hi[cols]
    w = lo + np.asarray(corner, dtype=np.float64) * (hi - lo)

    def rule(k: int, x: F64, u: F64 | None) -> F64:
        return np.broadcast_to(w, (x.shape[0], len(cols))).copy()

    return rule


def descent_rule(p: Problem, target: F64) -> Disturbance:
    """Adversarial bang-bang: at every sub-step, the corner of W that moves each state fastest
    towards its row of ``target`` (e.g. a point of a leak) under the held control — a greedy
    heuristic, not an optimum."""
    cols = list(p.disturbance_columns)
    lo, hi = p.var_lo[cols], p.var_hi[cols]
    k_w = len(cols)
    corners = [np.array([(c >> j) & 1 for j in range(k_w)], dtype=float) for c in range(1 << k_w)]
    order = [p.states.index(d) for d in p.dims]

    def rule(k: int, x: F64, u: F64 | None) -> F64:
        if u is None:  # what the controller reads at the sampling instant
            return np.broadcast_to(0.5 * (lo + hi), (x.shape[0], k_w)).copy()
        best = np.zeros((x.shape[0], k_w))
        score = np.full(x.shape[0], -np.inf)
        to = target - x[:, order]
        for c in corners:
            w = np.broadcast_to(lo + c * (hi - lo), (x.shape[0], k_w)).copy()
            sc = (_rhs(p, x, u, w)[:, order] * to).sum(axis=1)
            better = sc > score
            best[better], score[better] = w[better], sc[better]
        return best

    return rule
