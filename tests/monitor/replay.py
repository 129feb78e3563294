"""Simulating planted systems against their monitor: does any reading over-promise?

A reading of s safe steps at a sampling instant t_j promises that the path over
``[t_j, t_j + sΔt]`` never touches a dangerous cell (closed boxes) and stays in the domain.
:func:`violations` checks that promise on every sampled state of every simulated trajectory,
against every simulated point of the path (RK4 sub-steps).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abfcert.check.problem import Problem, compile_candidate
from abfcert.monitor import Monitor
from abfcert.monitor.simulate import (
    Disturbance,
    corner_rule,
    descent_rule,
    random_rule,
    simulate,
)
from abfcert.schema import load_candidate

SUBSTEPS = 20


def problem(candidate: bytes) -> Problem:
    return compile_candidate(load_candidate(candidate))


def touches_danger(mon: Monitor, pts: np.ndarray) -> np.ndarray:
    """Whether each point lies in a dangerous cell of the monitor's grid (any cell whose closed
    box holds it: both sides of an edge count) or outside the grid."""
    d = pts.shape[1]
    dangerous = mon.levels == 0
    inside = np.isfinite(pts).all(axis=1)
    ks = []
    for a in range(d):
        e = mon.grid.edges[a]
        inside &= (pts[:, a] >= e[0]) & (pts[:, a] <= e[-1])
        inner = e[1:-1]
        ks.append(
            (
                np.searchsorted(inner, pts[:, a], side="left"),
                np.searchsorted(inner, pts[:, a], side="right"),
            )
        )
    out = ~inside
    for corner in range(1 << d):
        idx = tuple(ks[a][(corner >> a) & 1] for a in range(d))
        idx = tuple(np.clip(k, 0, n - 1) for k, n in zip(idx, mon.shape, strict=True))
        out |= inside & dangerous[idx]
    return out


def starts(mon: Monitor, n: int, rng: np.random.Generator) -> np.ndarray:
    """Uniform points in uniformly chosen cells that are not dangerous."""
    cells = np.flatnonzero(mon.levels.ravel() > 0)
    pick = rng.choice(cells, n)
    lo, hi = mon.grid.boxes(pick)
    return lo + rng.uniform(size=lo.shape) * (hi - lo)


@dataclass(frozen=True)
class Replay:
    trajectories: int
    readings: int  # sampled states checked (reading ≥ 1 step)
    reached_danger: int  # trajectories whose path touches danger
    violations: int  # readings whose promise the path broke


def replay(mon: Monitor, p: Problem, x0: np.ndarray, periods: int, rule: Disturbance) -> Replay:
    sim = simulate(p, x0, periods, mon.dt, rule, substeps=SUBSTEPS)
    m, q, d = sim.path.shape
    danger = touches_danger(mon, sim.path.reshape(-1, d)).reshape(m, q)
    # next_danger[i, k]: the first path index ≥ k in danger (q if none)
    idx = np.where(danger, np.arange(q)[None, :], q)
    next_danger = np.minimum.accumulate(idx[:, ::-1], axis=1)[:, ::-1]
    steps = mon.check_many(sim.samples[:, :-1, :].reshape(-1, d)).steps.reshape(m, periods)
    j = np.arange(periods)[None, :]
    start = j * SUBSTEPS
    end = np.minimum((j + steps) * SUBSTEPS, q - 1)
    checked = steps >= 1
    broken = checked & (next_danger[np.arange(m)[:, None], start] <= end)
    return Replay(m, int(checked.sum()), int(danger.any(axis=1).sum()), int(broken.sum()))


def frontier(mon: Monitor) -> np.ndarray:
    """Dangerous cells next to a cell that is not (flat indices)."""
    danger = mon.levels == 0
    near_safe = np.zeros_like(danger)
    for axis in range(danger.ndim):
        for shift in (1, -1):
            near_safe |= np.roll(~danger, shift, axis=axis)
    return np.flatnonzero((danger & near_safe).ravel())


def leak_targets(mon: Monitor, x0: np.ndarray) -> np.ndarray:
    """For each start, the centre of the nearest dangerous cell (where an adversary steers)."""
    cells = frontier(mon)
    lo, hi = mon.grid.boxes(cells)
    centres = 0.5 * (lo + hi)
    dist = ((x0[:, None, :] - centres[None, :, :]) ** 2).sum(axis=2)
    return np.asarray(centres[np.argmin(dist, axis=1)])


def campaign(mon: Monitor, candidate: bytes, n: int, periods: int, seed: int) -> list[Replay]:
    """``n`` trajectories from the same seeded starts under each of: random disturbances, a
    random corner of W held constant, and the greedy adversary steering to the nearest
    dangerous cell."""
    p = problem(candidate)
    rng = np.random.default_rng(seed)
    x0 = starts(mon, n, rng)
    corners = rng.integers(0, 2, size=(n, len(p.disturbance_columns))).astype(float)
    return [
        replay(mon, p, x0, periods, random_rule(p, seed)),
        replay(mon, p, x0, periods, corner_rule(p, corners)),
        replay(mon, p, x0, periods, descent_rule(p, leak_targets(mon, x0))),
    ]
