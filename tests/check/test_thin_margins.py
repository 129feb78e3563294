"""The checker on thin margins and on candidates bound to fail (issue #19).

A sigmoid∘tanh barrier of the published shape, B = ρ − σ(u), u = g(x) + g(y),
g(a) = tanh(a − β) − tanh(a + β) (a bowl: four tanh units, weights ±1), under
f = −∇u + c·x²·e₁. Then L_f B = σ′(u)·(g′(x)² + g′(y)² − c x² g′(x)): on the level set through
(r, 0) it is smallest at (r, 0), where it is σ′·g′(r)(g′(r) − c r²), positive below a critical
radius r* and negative above. Levels are chosen (numerically, below) where that minimum is
+1e-4 (a barrier by a margin of 1e-4) and −1e-4 (a leak of depth 1e-4 on a small arc around
(r, 0)). The check must prove the first with no setting changed (adaptive refinement) and
prove a violation in every cell that the sampled leak arc crosses at the second.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from builders import custom_candidate, layer
from cases import run
from scipy.optimize import brentq

from abfcert.check.grid import Grid
from abfcert.check.status import VIOLATION

BETA, C = 0.625, 0.75  # exact decimals, so the equations mean the network's floats


def g(a: Any) -> Any:
    return np.tanh(a - BETA) - np.tanh(a + BETA)


def dg(a: Any) -> Any:
    return np.tanh(a + BETA) ** 2 - np.tanh(a - BETA) ** 2


def lie(x: Any, y: Any) -> Any:
    s = 1.0 / (1.0 + np.exp(-(g(x) + g(y))))
    return s * (1 - s) * (dg(x) ** 2 + dg(y) ** 2 - C * x**2 * dg(x))


def level_rho(margin: float) -> float:
    """ρ such that min over {B = 0} of L_f B is ``margin`` (attained at (r, 0))."""
    r = brentq(lambda t: lie(t, 0.0) - margin, 0.9, 1.1, xtol=1e-15)
    return 1.0 / (1.0 + math.exp(-(g(r) + g(0.0))))


def thin_candidate(rho: float, cells: int = 80) -> dict[str, Any]:
    t = "tanh({v} - 0.625)**2 - tanh({v} + 0.625)**2"
    return custom_candidate(
        equations={"x": t.format(v="x") + " + 0.75*x**2", "y": t.format(v="y")},
        states=["x", "y"],
        barrier={
            "inputs": [{"source": "x"}, {"source": "y"}],
            "layers": [
                layer(
                    [[1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 1.0]],
                    [-BETA, BETA, -BETA, BETA],
                    "tanh",
                ),
                layer([[1.0, -1.0, 1.0, -1.0]], [0.0], "sigmoid"),
                layer([[-1.0]], [rho], "identity"),
            ],
        },
        domain=([-2.0, -2.0], [2.0, 2.0]),
        cells=[cells, cells],
        unsafe=[{"dims": ["x"], "lo": [1.8], "hi": [2.0]}],
        initial=[{"dims": ["x", "y"], "lo": [-0.1, -0.1], "hi": [0.1, 0.1]}],
        name="thin-margin",
    )


def leak_arc(rho: float, n: int = 200_000) -> np.ndarray:
    """Points of {B = 0} (dense in angle) where L_f B < 0."""
    u0 = math.log(rho / (1 - rho))
    theta = np.linspace(-0.2, 0.2, n)  # the leak is a small arc around the positive x-axis
    lo, hi = np.full(n, 0.5), np.full(n, 1.5)
    for _ in range(80):  # bisection for s with u(s cos θ, s sin θ) = u0 (u increases in s)
        mid = 0.5 * (lo + hi)
        above = g(mid * np.cos(theta)) + g(mid * np.sin(theta)) > u0
        hi, lo = np.where(above, mid, hi), np.where(above, lo, mid)
    pts = np.stack([lo * np.cos(theta), lo * np.sin(theta)], axis=1)
    return pts[lie(pts[:, 0], pts[:, 1]) < 0]


def test_a_margin_of_1e_4_is_proved_with_adaptive_refinement_and_no_flag() -> None:
    pred = run(thin_candidate(level_rho(+1e-4))).predicate
    assert (pred.verdict.evidence, pred.verdict.klass) == ("proved", "barrier"), pred.verdict
    assert pred.verdict.rejection is None and pred.verdict.summary.startswith("proved barrier")
    ref = pred.refinement
    assert ref is not None and ref.budget_exhausted == 0
    # the thin part needed far more than the old fixed depth of 2
    assert len(ref.depth_needed) - 1 >= 4, ref.depth_needed


def test_a_leak_of_depth_1e_4_is_a_proven_violation_in_every_cell_of_its_arc() -> None:
    rho = level_rho(-1e-4)
    res = run(thin_candidate(rho))
    pred = res.predicate
    arc = leak_arc(rho)
    assert arc.shape[0] > 100
    grid = Grid.build([-2.0, -2.0], [2.0, 2.0], [80, 80])
    idx = [np.searchsorted(e, arc[:, i], side="right") - 1 for i, e in enumerate(grid.edges)]
    leaking = np.unique(np.ravel_multi_index(tuple(idx), grid.shape))
    assert (res.cells.status[leaking] == VIOLATION).all(), res.cells.status[leaking]
    assert pred.verdict.klass == "rejected" and pred.verdict.rejection == "proven"
    assert "proven violation" in pred.verdict.summary
    # the witnesses are where the analysis says: on the arc near (r, 0)
    for w in pred.witnesses:
        x = 0.5 * (w.box.lo[0] + w.box.hi[0])
        y = 0.5 * (w.box.lo[1] + w.box.hi[1])
        assert 0.95 < x < 1.02 and abs(y) < 0.05 and lie(x, y) < 0


@pytest.mark.parametrize("depth", [0, 8, 30])
def test_a_safe_set_covering_the_domain_is_refuted_at_once_at_any_depth(depth: int) -> None:
    """B = 10 − x² − y² ≥ 2 on the whole domain: enclosure and separation must fail, and
    both failures are proved at the first level (one box per cell), whatever the depth."""
    c = thin_candidate(0.5, cells=200)
    c["barrier"]["layers"] = [
        layer([[1.0, 0.0], [0.0, 1.0]], [0.0, 0.0], "square"),
        layer([[-1.0, -1.0]], [10.0], "identity"),
    ]
    pred = run(c, depth=depth).predicate
    enc = pred.enclosure
    assert not enc.proved and enc.proven_failures == enc.failed == enc.cells_checked
    assert enc.leaves_examined == enc.cells_checked  # refuted before any split
    unsafe = pred.separation.unsafe[0]
    assert not unsafe.proved and unsafe.proven_failures == unsafe.cells
    assert unsafe.leaves_examined == unsafe.cells
    assert pred.verdict.rejection == "proven"
    assert "B ≥ 0 proved at a point of" in pred.verdict.summary
