"""The sample-and-hold loop (issue #17): a known answer and the held-state enclosure against
simulation.

Plant ẋ = x + u (both coordinates), control u = −k x held over each period Δt, B = 1 − |x|².
Over a period from x_k the state is x(s) = r(s) x_k with r(s) = k/a − (k/a − 1) e^{as} (a = 1,
k = 3): r decreases from 1, and the held loop is safe exactly when r(Δt) ≥ −1, i.e.
Δt ≤ Δt* = ln((k + a)/(k − a))/a = ln 2. A crossing of the circle at s has L_f B =
−2a + 2k/r(s), negative exactly on the overshoot r(s) ≤ −1 (only possible when Δt > Δt*):
above Δt* every point of the circle can be an exit, so no cell may be certified there.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from builders import custom_candidate, quadratic_barrier, to_bytes
from cases import run

import abfcert.check.bounds as bounds
from abfcert.check.bounds import held_state_boxes, variable_boxes
from abfcert.check.grid import Grid
from abfcert.check.problem import compile_candidate
from abfcert.schema import load_candidate

A, K = 1.0, 3.0
DT_STAR = math.log((K + A) / (K - A)) / A


def held(dt: float, cells: int = 40) -> dict[str, object]:
    c = custom_candidate(
        equations={"x": "x + u1", "y": "y + u2"},
        states=["x", "y"],
        controls=[{"name": "u1", "lo": -10.0, "hi": 10.0}, {"name": "u2", "lo": -10.0, "hi": 10.0}],
        laws={"u1": "-3*x", "u2": "-3*y"},
        barrier=quadratic_barrier(["x", "y"], rotation=0.3),
        domain=([-2.0, -2.0], [2.0, 2.0]),
        cells=[cells, cells],
        unsafe=[{"dims": ["x"], "lo": [1.5], "hi": [2.0]}],
        initial=[{"dims": ["x", "y"], "lo": [-0.2, -0.2], "hi": [0.2, 0.2]}],
    )
    c["loop"] = {"kind": "zero_order_hold", "dt": dt}
    return c


def r(s: np.ndarray) -> np.ndarray:
    return K / A - (K / A - 1.0) * np.exp(A * s)


def test_the_held_loop_is_proved_well_below_the_critical_period() -> None:
    pred = run(held(DT_STAR / 4)).predicate
    assert (pred.verdict.evidence, pred.verdict.klass) == ("proved", "barrier"), pred.verdict
    assert "sample-and-hold" in pred.claim.text


def test_nothing_is_certified_on_the_circle_above_the_critical_period() -> None:
    pred = run(held(1.2 * DT_STAR)).predicate
    assert pred.counts.certified_with_zero == 0 and pred.verdict.klass == "rejected"
    assert pred.counts.violation == 0  # witnesses refute the continuous loop only


def _simulated_periods(dt: float, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """States x(s) of held periods from x_k ∈ {B ≥ 0}, and for each the whole period before it
    (x(t) for t ∈ [0, s], 64 samples)."""
    rng = np.random.default_rng(seed)
    rad = np.sqrt(rng.uniform(0, 1, n))
    ang = rng.uniform(0, 2 * np.pi, n)
    xk = np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=1)
    s = rng.uniform(0, dt, n)
    t = s[:, None] * np.linspace(0, 1, 64)[None, :]
    path = r(t)[:, :, None] * xk[:, None, :]
    ok = np.abs(r(s)) <= 1.0  # still in the disc (the period before a first exit)
    return path[ok, -1], path[ok]


@pytest.mark.parametrize("fraction", [0.25, 0.9])
def test_no_simulated_period_leaves_the_enclosure(fraction: float) -> None:
    ends, _ = run_enclosure(fraction * DT_STAR, shrink=1.0)
    assert ends == 0, f"{ends} simulated states outside the held-state enclosure"


def test_shrinking_the_period_in_the_enclosure_is_caught() -> None:
    ends, _ = run_enclosure(0.9 * DT_STAR, shrink=0.25)
    assert ends > 0


def run_enclosure(dt: float, *, shrink: float) -> tuple[int, int]:
    """Simulated held periods against the enclosure of the cell each one ends in (computed
    for ``shrink·dt``, a mutation when < 1): the number of path points outside it."""
    p = compile_candidate(load_candidate(to_bytes(held(dt))))
    grid = Grid.build([-2.0, -2.0], [2.0, 2.0], [40, 40])
    ends, paths = _simulated_periods(dt, 20_000, seed=7)
    idx = [
        np.clip(np.searchsorted(e, ends[:, i], side="right") - 1, 0, 39)
        for i, e in enumerate(grid.edges)
    ]
    cell = np.ravel_multi_index(tuple(idx), grid.shape)
    lo, hi = grid.boxes(cell)
    v_lo, v_hi = variable_boxes(p, lo, hi)
    e_lo, e_hi = held_state_boxes(p, v_lo, v_hi, shrink * dt)
    inside = (paths >= e_lo[:, None, :2]) & (paths <= e_hi[:, None, :2])
    return int((~inside.all(axis=2)).sum()), int(paths.shape[0])


def test_the_contraction_is_what_makes_it_tight(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without contraction (the velocity bound over the whole actuator box only), the same
    held loop at Δt*/4 certifies less."""
    tight = run(held(DT_STAR / 4)).predicate.counts.certified
    monkeypatch.setattr(bounds, "CONTRACTIONS", 0)
    loose = run(held(DT_STAR / 4)).predicate.counts.certified
    assert loose < tight


def _quarters(lo: np.ndarray, hi: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, ...]:
    """The quarter of each box (split at its centre) that holds each end point."""
    mid = 0.5 * (lo + hi)
    upper = ends >= mid
    return np.where(upper, mid, lo), np.where(upper, hi, mid)


@pytest.mark.parametrize(("start_from", "expect_outside"), [("parent", False), ("child", True)])
def test_a_sub_leaf_contracts_soundly_from_its_parents_enclosure(
    start_from: str, expect_outside: bool
) -> None:
    """Refinement: a sub-leaf's enclosure starts from its parent's (a trajectory reaching the
    sub-leaf reaches the parent box at the same time) and still holds every simulated period
    ending in it; started instead from an enclosure of the sub-leaf box itself (a mutation: not
    an enclosure of the period), simulated periods leave it."""
    dt = 0.9 * DT_STAR
    p = compile_candidate(load_candidate(to_bytes(held(dt))))
    grid = Grid.build([-2.0, -2.0], [2.0, 2.0], [40, 40])
    ends, paths = _simulated_periods(dt, 20_000, seed=11)
    idx = [
        np.clip(np.searchsorted(e, ends[:, i], side="right") - 1, 0, 39)
        for i, e in enumerate(grid.edges)
    ]
    lo, hi = grid.boxes(np.ravel_multi_index(tuple(idx), grid.shape))
    parent_e = held_state_boxes(p, *variable_boxes(p, lo, hi), dt)
    c_lo, c_hi = _quarters(lo, hi, ends)
    start = (parent_e[0][:, :2], parent_e[1][:, :2]) if start_from == "parent" else (c_lo, c_hi)
    e_lo, e_hi, _ = bounds.held_enclosure(p, *variable_boxes(p, c_lo, c_hi), dt, start)
    assert np.all(e_lo[:, :2] >= parent_e[0][:, :2]) and np.all(e_hi[:, :2] <= parent_e[1][:, :2])
    inside = (paths >= e_lo[:, None, :2]) & (paths <= e_hi[:, None, :2])
    outside = int((~inside.all(axis=2)).sum())
    assert (outside > 0) == expect_outside, outside


def test_refinement_inherits_the_enclosure_and_decides_as_before() -> None:
    """The held loop's refined check (sub-leaves from their parents' enclosures) proves the
    known answer at Δt*/4 and certifies nothing on the circle above Δt*, at depth 4 too."""
    c = held(DT_STAR / 4, cells=12)
    pred = run(c, depth=4).predicate
    assert (pred.verdict.evidence, pred.verdict.klass) == ("proved", "barrier"), pred.verdict
    pred = run(held(1.2 * DT_STAR, cells=12), depth=4).predicate
    assert pred.counts.certified_with_zero == 0
