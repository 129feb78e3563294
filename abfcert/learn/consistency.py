"""Closed-loop consistency: integrate the *continuous* loop ẋ = f(x, sat(g(x)), κ(t)) from
states in {B ≥ 0} and locate every exit from {B ≥ 0}; each must cross an uncertified leaf of
the check (certified leaves have L_f B > τ on B = 0 for every κ, so no exit can cross them).

For a barrier over observed dimensions the loop runs on full states: the initial observations
lie in {B ≥ 0}, their hidden states are drawn uniformly from the candidate's box H, and each
exit records whether the hidden state was still in H (the certificate covers h ∈ H only; an
exit through a certified leaf with h outside H contradicts nothing, one with h in H would).

Integration: RK4 with step ``dt`` and the control re-evaluated at every stage (continuous
feedback, not the env's zero-order hold); κ held per step, either the worst case (the endpoint
of [κ_min, κ_max] minimising ∇B·f at the step's start — f is monotone in κ) or a random
piecewise-constant track. An exit is a step with B ≥ 0 at its start and B < 0 at its end; the
crossing point (B = 0) is found by bisection on the step length.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from abfcert.learn.controller import Controller
from abfcert.learn.instance import CONTROLS, Instance
from abfcert.learn.quickcheck import barrier_screen
from abfcert.learn.tracks import random_tracks
from abfcert.systems.simulate import rhs


@dataclass(frozen=True)
class Exit:
    trajectory: int
    time: float
    point: tuple[float, ...]  # over the barrier's dimensions
    kappa: float
    lie: float  # ∇B·f at the crossing (the continuous loop's, at that κ)
    in_uncertified_leaf: bool
    cells: tuple[int, ...]  # uncertified base cells whose leaves' hull contains the point
    hidden: tuple[float, ...] = ()  # the hidden state at the crossing
    hidden_in_box: bool = True


@dataclass
class Consistency:
    trajectories: int
    mode: str
    exits: list[Exit] = field(default_factory=list)

    hidden_left_box: int = 0  # trajectories whose hidden state left H at some step

    @property
    def consistent(self) -> bool:
        """Every exit crosses an uncertified leaf, or happens with the hidden state outside H
        (where the certificate claims nothing)."""
        return all(e.in_uncertified_leaf or not e.hidden_in_box for e in self.exits)

    def summary(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "mode": self.mode,
            "trajectories": self.trajectories,
            "exits": len(self.exits),
            "exits_through_uncertified_leaves": sum(e.in_uncertified_leaf for e in self.exits),
            "consistent": self.consistent,
            "crossings": [
                {
                    "trajectory": e.trajectory,
                    "time": round(e.time, 4),
                    "point": list(e.point),
                    "kappa": e.kappa,
                    "lie": e.lie,
                    "cells": list(e.cells),
                    **(
                        {"hidden": list(e.hidden), "hidden_in_box": e.hidden_in_box}
                        if e.hidden
                        else {}
                    ),
                }
                for e in self.exits[:50]
            ],
        }
        if any(e.hidden for e in self.exits) or self.hidden_left_box:
            out["exits_with_hidden_outside_box"] = sum(not e.hidden_in_box for e in self.exits)
            out["trajectories_hidden_left_box"] = self.hidden_left_box
        return out


@dataclass(frozen=True)
class Leaks:
    """Uncertified base cells and the hulls of their uncertified leaves (from a check)."""

    cells: np.ndarray
    lo: np.ndarray
    hi: np.ndarray

    @staticmethod
    def from_result(result: Any) -> Leaks:
        from abfcert.check.cells import UNDECIDED, VIOLATION

        c = result.cells
        st = c.status[np.searchsorted(c.index, c.b_index)]
        unc = (st == UNDECIDED) | (st == VIOLATION)
        return Leaks(c.b_index[unc], c.leak_lo[unc], c.leak_hi[unc])

    @staticmethod
    def from_certificate(predicate: Any) -> Leaks:
        """The uncertified base cells of a certificate's decisions, each cell's whole box
        standing in for its leaves' hull (a coarser, still sound, match: a leaf lies in its
        cell). For a check too long to repeat beside the closed loop."""
        from abfcert.check.decisions import decode_decisions
        from abfcert.check.grid import Grid
        from abfcert.check.status import UNDECIDED, VIOLATION

        g = predicate.grid
        grid = Grid.build(list(g.lo), list(g.hi), list(g.cells))
        st = decode_decisions(predicate.decisions, grid.n_cells)
        cells = np.nonzero((st == UNDECIDED) | (st == VIOLATION))[0].astype(np.int64)
        lo, hi = grid.boxes(cells)
        return Leaks(cells, lo, hi)

    def containing(self, x: np.ndarray, tol: np.ndarray) -> np.ndarray:
        inside = np.all((self.lo - tol <= x) & (x <= self.hi + tol), axis=1)
        return self.cells[inside]  # type: ignore[no-any-return]


class Loop:
    """The continuous closed loop of a candidate (its controller, its barrier)."""

    def __init__(self, candidate: dict[str, Any], instance: Instance) -> None:
        self.instance = instance
        self.barrier = candidate["barrier"]
        self.policy = Controller.from_block(
            candidate["controller"],
            instance.action_low,
            instance.action_high,
            CONTROLS,
            instance.variables,
        )
        self.f = rhs(instance.model())
        self.obs = list(instance.obs_columns)
        hb = candidate.get("hidden")
        self.h_lo = None if hb is None else np.array(hb["lo"])
        self.h_hi = None if hb is None else np.array(hb["hi"])

    def field(self, x: np.ndarray, k: np.ndarray) -> np.ndarray:
        return self.f(x, self.policy(x, k[:, None]), k[:, None])

    def in_box(self, x: np.ndarray) -> np.ndarray:
        """Rows whose hidden state lies in H (all rows without hidden states)."""
        if self.h_lo is None:
            return np.ones(x.shape[0], dtype=bool)
        h = x[:, list(self.instance.hidden_columns)]
        return np.all((h >= self.h_lo) & (h <= self.h_hi), axis=1)  # type: ignore[no-any-return]

    def step(self, x: np.ndarray, k: np.ndarray, h: np.ndarray | float) -> np.ndarray:
        h = np.asarray(h, dtype=np.float64).reshape(-1, 1) if np.ndim(h) else h
        k1 = self.field(x, k)
        k2 = self.field(x + 0.5 * h * k1, k)
        k3 = self.field(x + 0.5 * h * k2, k)
        k4 = self.field(x + h * k3, k)
        return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)  # type: ignore[no-any-return]

    def b(self, x: np.ndarray) -> np.ndarray:
        return barrier_screen(self.barrier, x[:, self.obs])[0]

    def lie(self, x: np.ndarray, k: np.ndarray) -> np.ndarray:
        _, g = barrier_screen(self.barrier, x[:, self.obs])
        return (g * self.field(x, k)[:, self.obs]).sum(axis=1)  # type: ignore[no-any-return]

    def worst_kappa(self, x: np.ndarray) -> np.ndarray:
        """Per row, the end of [κ_min, κ_max] that minimises ∇B·f (f is monotone in κ; a
        policy that reads κ is evaluated at each end)."""
        lo, hi = self.instance.kappa
        n = x.shape[0]
        _, g = barrier_screen(self.barrier, x[:, self.obs])
        k = np.r_[np.full(n, lo), np.full(n, hi)][:, None]
        xx = np.concatenate([x, x])
        both = self.f(xx, self.policy(xx, k), k)[:, self.obs]
        l_lo = (g * both[:n]).sum(axis=1)
        l_hi = (g * both[n:]).sum(axis=1)
        return np.where(l_lo <= l_hi, lo, hi)


def _with_hidden(rng: np.random.Generator, loop: Loop, obs: np.ndarray) -> np.ndarray:
    """Full states from observations, the hidden part uniform in H (identity when every
    state is observed)."""
    inst = loop.instance
    if not inst.hidden:
        return obs
    x = np.empty((obs.shape[0], inst.n_states))
    x[:, loop.obs] = obs
    assert loop.h_lo is not None and loop.h_hi is not None
    x[:, list(inst.hidden_columns)] = rng.uniform(
        loop.h_lo, loop.h_hi, size=(obs.shape[0], loop.h_lo.size)
    )
    return x


def initial_states(rng: np.random.Generator, loop: Loop, leaks: Leaks, n: int) -> np.ndarray:
    """``n`` states with B ≥ 0: half uniform in {B ≥ 0}, half drawn in the uncertified cells'
    leaf hulls (where exits can happen), when there are any; hidden states uniform in H."""
    inst = loop.instance
    d = inst.lo.size
    want_near = n // 2 if leaks.cells.size else 0
    near = np.empty((0, d))
    for _ in range(200):
        if near.shape[0] >= want_near:
            break
        j = rng.integers(0, leaks.cells.size, size=4 * want_near)
        x = rng.uniform(leaks.lo[j], leaks.hi[j])
        near = np.concatenate([near, x[loop.b(_as_full(loop, x)) >= 0]])
    far = np.empty((0, d))
    for _ in range(200):
        if far.shape[0] >= n - min(near.shape[0], want_near):
            break
        x = rng.uniform(inst.lo, inst.hi, size=(20 * n, d))
        far = np.concatenate([far, x[loop.b(_as_full(loop, x)) >= 0]])
    out = np.concatenate([near[:want_near], far[: n - min(near.shape[0], want_near)]])
    if out.shape[0] < n:
        raise RuntimeError("could not draw enough initial states in {B ≥ 0}")
    return _with_hidden(rng, loop, out)


def recorded_starts(
    rng: np.random.Generator, loop: Loop, candidate: dict[str, Any], n: int
) -> np.ndarray:
    """``n`` of the candidate's recorded full states with B ≥ 0, drawn uniformly (without
    replacement), half of them from those nearest the zero level (the lowest B)."""
    fs = candidate.get("samples", {}).get("full_states")
    if not fs or not fs.get("points"):
        raise ValueError("starts at recorded states need the candidate's samples.full_states")
    order = [fs["dims"].index(s) for s in loop.instance.states]
    x = np.array(fs["points"], dtype=np.float64)[:, order]
    b = loop.b(x)
    pool = np.nonzero(b >= 0)[0]
    if pool.size < n:
        raise RuntimeError(f"only {pool.size} recorded states lie in {{B ≥ 0}}, {n} wanted")
    low = pool[np.argsort(b[pool])[: max(n, pool.size // 10)]]  # the tenth nearest the level
    near = rng.choice(low, size=n // 2, replace=False)
    rest = rng.choice(np.setdiff1d(pool, near), size=n - near.size, replace=False)
    return x[np.concatenate([near, rest])]  # type: ignore[no-any-return]


def _as_full(loop: Loop, obs: np.ndarray) -> np.ndarray:
    """Observations placed in full-state rows (B reads only the observed columns)."""
    if not loop.instance.hidden:
        return obs
    x = np.zeros((obs.shape[0], loop.instance.n_states))
    x[:, loop.obs] = obs
    return x


def check_consistency(
    candidate: dict[str, Any],
    result: Any,
    instance: Instance,
    *,
    n: int = 200,
    duration: float = 5.0,
    dt: float = 0.005,
    mode: str = "worst",
    seed: int = 0,
    leaks: Leaks | None = None,
    starts: str = "drawn",
) -> Consistency:
    """Integrate from ``n`` states in {B ≥ 0}; every exit is located and matched against the
    uncertified leaves of ``result`` (an :class:`abfcert.check.run.CheckResult`), or against
    ``leaks`` when given (e.g. :meth:`Leaks.from_certificate`; ``result`` is then unused).
    ``starts``: ``drawn`` (:func:`initial_states`: hidden states uniform in H) or
    ``recorded`` (:func:`recorded_starts`: the candidate's recorded full states, whose hidden
    states the closed loop produced)."""
    rng = np.random.default_rng(seed)
    loop = Loop(candidate, instance)
    leaks = Leaks.from_result(result) if leaks is None else leaks
    if starts not in ("drawn", "recorded"):
        raise ValueError(f"starts must be 'drawn' or 'recorded', not {starts!r}")
    drawn = starts == "drawn"
    x = initial_states(rng, loop, leaks, n) if drawn else recorded_starts(rng, loop, candidate, n)
    tracks = random_tracks(rng, n, instance.kappa) if mode == "random" else None
    tol = 1e-7 * (instance.hi - instance.lo)
    s = np.zeros(n)
    out = Consistency(n, mode)
    bx = loop.b(x)
    left = ~loop.in_box(x)
    hid = list(instance.hidden_columns)
    for i in range(round(duration / dt)):
        k = loop.worst_kappa(x) if tracks is None else tracks.at(s)
        if tracks is not None:
            s = s + dt * instance.arc_rate(x, k)
        nxt = loop.step(x, k, dt)
        bn = loop.b(nxt)
        j = np.nonzero((bx >= 0) & (bn < 0))[0]
        if j.size:
            pts, tau = _crossings(loop, x[j], k[j], dt)
            lies = loop.lie(pts, k[j])
            inside = loop.in_box(pts)
            for row, p, t, lie, ok in zip(j, pts, tau, lies, inside, strict=True):
                o = p[loop.obs]
                cells = leaks.containing(o, tol)
                out.exits.append(
                    Exit(
                        int(row),
                        (i + t) * dt,
                        tuple(float(v) for v in o),
                        float(k[row]),
                        float(lie),
                        bool(cells.size),
                        tuple(int(c) for c in cells),
                        tuple(float(v) for v in p[hid]),
                        bool(ok),
                    )
                )
        x, bx = nxt, bn
        left |= ~loop.in_box(x) & (bx >= 0)
    out.hidden_left_box = int(left.sum()) if instance.hidden else 0
    return out


def _crossings(
    loop: Loop, x: np.ndarray, k: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """The points where B = 0 on the RK4 steps from the rows of ``x`` (bisection on each
    step's length, all rows at once); returns them and the step fractions."""
    a = np.zeros(x.shape[0])
    b = np.full(x.shape[0], dt)
    for _ in range(48):
        m = 0.5 * (a + b)
        ok = loop.b(loop.step(x, k, m)) >= 0
        a = np.where(ok, m, a)
        b = np.where(ok, b, m)
    return loop.step(x, k, b), b / dt
