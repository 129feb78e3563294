"""The limit of a barrier over the observed errors under a hidden box: the cone, the lemma's
rows, the share bound, and the checker never certifying what the lemma forbids."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from abfcert.learn import observed_limit as ol
from abfcert.learn.instance import DYNAMIC, KINEMATIC

ROOT = Path(__file__).resolve().parents[2]
D_EDGES, T_EDGES = np.linspace(-3, 3, 151), np.linspace(-1, 1, 151)
H0 = ([9.0, -0.2, -0.1], [11.0, 0.2, 0.1])  # the initial hidden box
KAPPA = ([-0.02], [0.02])
FLOW_H0 = ol.ObservedFlow.of(DYNAMIC.model(), (0, 1), *H0, *KAPPA)

vectors = st.lists(
    st.tuples(st.floats(-10, 10), st.floats(-10, 10)).filter(lambda v: math.hypot(*v) > 1e-3),
    min_size=1,
    max_size=12,
)


@settings(max_examples=300, deadline=None)
@given(vectors, st.floats(0, 1))
def test_the_arc_is_exactly_the_directions_that_pass(
    vs: list[tuple[float, float]], u: float
) -> None:
    f = np.array(vs)
    arc = ol.admissible_arc(f)
    if arc is None:
        phis = np.linspace(0, 2 * math.pi, 721)
        g = np.stack([np.cos(phis), np.sin(phis)], axis=1)
        assert not np.any(np.all(g @ f.T > 1e-9, axis=1))
        return
    a, b = arc
    assert 0 < b - a <= math.pi + 1e-12
    inside = a + (0.02 + 0.96 * u) * (b - a)
    assert np.all(f @ [math.cos(inside), math.sin(inside)] > 0)
    for out in (a - 1e-3, b + 1e-3):
        assert np.any(f @ [math.cos(out), math.sin(out)] < 0)


def test_opposite_flows_leave_no_direction() -> None:
    assert ol.admissible_arc(np.array([[1.0, 0.0], [-1.0, 0.0]])) is None
    assert ol.admissible_arc(np.array([[1.0, 0.0], [0.0, 0.0]])) is None
    a, b = ol.admissible_arc(np.array([[1.0, 0.0], [0.0, 1.0]]))  # type: ignore[misc]
    assert a == pytest.approx(0.0) and b == pytest.approx(math.pi / 2)


@pytest.fixture(scope="module")
def rows_h0() -> list[ol.RowLimit]:
    return ol.row_limits(FLOW_H0, (D_EDGES, T_EDGES))


def test_the_lemma_rows_with_the_initial_hidden_box(rows_h0: list[ol.RowLimit]) -> None:
    """Above θ* = atan(0.2/9) every h gives ḋ_e > 0 while κ = 0, r = ±0.1 gives θ̇_e both
    signs: exits cannot pass, entries can; mirrored below; neither in the band."""
    star = math.atan(0.2 / 9)
    for r in rows_h0:
        if r.lo > star:
            assert (r.exits, r.entries) == (False, True), r
        elif r.hi < -star:
            assert (r.exits, r.entries) == (True, False), r
        elif -star < r.lo and r.hi < star:
            assert (r.exits, r.entries) == (False, False), r
        assert math.isfinite(r.slope)  # g_d = 0 never passes: r = ±0.1 flips θ̇_e
    assert sum(r.bad_crossings == 2 for r in rows_h0) == 2


def test_a_larger_box_never_raises_the_bound(rows_h0: list[ol.RowLimit]) -> None:
    wide = ol.ObservedFlow.of(DYNAMIC.model(), (0, 1), [8.5, -1, -0.5], [11.5, 1, 0.5], *KAPPA)
    big = ol.row_limits(wide, (D_EDGES, T_EDGES))
    for s in (0.3, 0.6, 0.99):
        assert ol.share_bound(big, (-s, s)) <= ol.share_bound(rows_h0, (-s, s))
    best, span = ol.best_share_bound(rows_h0, (-0.2, 0.2))
    assert ol.share_bound(rows_h0, span) == best
    assert best < 0.9  # under half of every level's crossings, slope allowance included


def test_a_policy_that_steers_the_observed_flow_is_refused() -> None:
    with pytest.raises(ValueError, match="reads a control"):
        ol.ObservedFlow.of(KINEMATIC.model(), (0, 1), [30.0], [30.0], *KAPPA)


@pytest.mark.slow
def test_the_checker_never_certifies_what_the_lemma_forbids(rows_h0: list[ol.RowLimit]) -> None:
    """The shipped dynamic candidate with H = the initial hidden box (the checker certifies
    about a third of its boundary at depth 0): no certified cell holds an exit above the band
    or an entry below it, every certified cell's sampled zeros have ∇B in the cone, and the
    certified share stays under the bound for the candidate's own θ_e-span."""
    import abfcert
    from abfcert.api import build_settings
    from abfcert.check.decisions import decode_decisions
    from abfcert.check.problem import compile_candidate
    from abfcert.check.status import CERTIFIED, INSIDE
    from abfcert.learn.hiddensearch import with_box
    from abfcert.schema import load_candidate

    cand = json.loads((ROOT / "certificates" / "dynamic" / "candidate.json").read_text())
    data = with_box(cand, np.array(H0[0]), np.array(H0[1]))
    pred = abfcert.check(data, settings=build_settings(depth=0, near_boundary_only=True)).predicate
    status = decode_decisions(pred.decisions, 22_500).reshape(150, 150)
    assert pred.counts.certified_with_zero > 50  # the test has teeth: the checker certifies

    p = compile_candidate(load_candidate(data))
    scan = ol.scan_zeros(p.barrier.points, p.barrier.gradient_points, FLOW_H0, D_EDGES, rows_h0)
    forbidden = np.concatenate([scan.exit_cells, scan.entry_cells])
    assert forbidden.shape[0] > 100
    assert not any(status[i, j] == CERTIFIED for i, j in forbidden)
    certified = {(int(i), int(j)) for i, j in zip(*np.nonzero(status == CERTIFIED), strict=True)}
    for (i, j), ok in zip(scan.cells.tolist(), scan.admissible.tolist(), strict=True):
        assert ok or (i, j) not in certified

    js = np.nonzero((status >= INSIDE).any(axis=0))[0]
    span = (rows_h0[int(js.min())].lo, rows_h0[int(js.max())].hi)
    share = pred.counts.certified_with_zero / pred.counts.proven_zero
    assert share <= ol.share_bound(rows_h0, span)
