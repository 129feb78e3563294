"""Known answers of the checker at 4-D and 5-D (issue 13): the n-D ball of :func:`cases.ball`.

The grids and refinement are n-D throughout (2^d children per split, 1 + 2^d zero probes,
blocks of 4^d and 2^d cells in the classification); these pin that down on analytic barriers
whose answers are known: a stable linear system (a barrier, every zero certified) and the same
ball with a constant drift (it leaks exactly on the cap x_0 > 1/k, whose area share is known)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from cases import ball, cap_share, run
from property_tools import roots_in_certified_cells_are_sound

SIZES = {4: 10, 5: 8}
"""Cells per edge of the toy grids (10^4 and 8^5 cells)."""


@pytest.mark.parametrize("n", [4, 5])
def test_stable_ball_is_a_proved_barrier(n: int) -> None:
    res = run(ball(n, SIZES[n]))
    pred = res.predicate
    assert (pred.verdict.evidence, pred.verdict.klass) == ("proved", "barrier")
    assert pred.epsilon.cells == 0.0 and pred.counts.uncertified == 0
    assert pred.counts.certified_with_zero > 0
    assert pred.separation.proved and pred.enclosure.proved
    assert len(pred.epsilon.per_class) == n
    # every boundary cell can meet the unit sphere: its centre lies within half a cell
    # diagonal of it
    from abfcert.check.grid import Grid

    h = 3.0 / SIZES[n]
    g = Grid.build([-1.5] * n, [1.5] * n, [SIZES[n]] * n)
    b_lo, b_hi = g.boxes(res.cells.b_index)
    centre_r = np.linalg.norm(0.5 * (b_lo + b_hi), axis=1)
    assert (np.abs(centre_r - 1.0) <= 0.5 * h * math.sqrt(n) + 1e-12).all()


DEPTHS = {4: 3, 5: 1}
"""Refinement levels of the drifting ball (a 5-D split has 32 children)."""


def leak_ok(n: int, k: float = 2.0) -> bool:
    """The drifting ball: violations proved only on the leaking cap, ε_area within 0.1 of the
    cap's known share, and every root of B in a certified cell truly has L_f B ≥ 0."""
    res = run(ball(n, SIZES[n], k), depth=DEPTHS[n])
    pred = res.predicate
    h = 3.0 / SIZES[n]
    if pred.verdict.klass != "rejected" or pred.counts.violation == 0:
        return False
    for w in pred.witnesses:
        x = [0.5 * (a + b) for a, b in zip(w.box.lo, w.box.hi, strict=True)]
        if x[0] < 1.0 / k or abs(math.hypot(*x) - 1.0) > h:
            return False  # a proven violation off the leaking cap would be a false proof
    area = pred.epsilon.area_estimate
    if area is None or abs(area - cap_share(n, 1.0 / k)) > 0.1:
        return False
    return roots_in_certified_cells_are_sound(res, seed=7, segments=3000)


@pytest.mark.parametrize("n", [4, 5])
def test_drifting_ball_leaks_on_its_cap(n: int) -> None:
    assert leak_ok(n)


def test_cap_shares_match_a_monte_carlo_estimate() -> None:
    """The closed forms against uniform points on the sphere (normalised Gaussians)."""
    rng = np.random.default_rng(0)
    for n in (3, 4, 5):
        x = rng.standard_normal((200_000, n))
        x0 = x[:, 0] / np.linalg.norm(x, axis=1)
        for t in (-0.3, 0.0, 0.5):
            assert abs(cap_share(n, t) - float((x0 > t).mean())) < 0.005


def test_a_corner_sum_lie_bound_is_caught_at_5d(monkeypatch: pytest.MonkeyPatch) -> None:
    """Planted bug: the Lie bound pairs lower with lower and upper with upper (not an
    enclosure). At 5-D it certifies leaking cells; the known-answer check sees it."""
    import abfcert.check.bounds as bounds

    def corner_sum(g_lo, g_hi, f_lo, f_hi):  # type: ignore[no-untyped-def]
        return np.minimum((g_lo * f_lo).sum(axis=-1), (g_hi * f_hi).sum(axis=-1))

    assert leak_ok(5)
    monkeypatch.setattr(bounds, "dot_lower", corner_sum)
    assert not leak_ok(5)
