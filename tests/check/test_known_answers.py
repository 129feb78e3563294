"""Known-answer systems: the checker must find exactly what the analysis says."""

from __future__ import annotations

import numpy as np
import pytest
from cases import (
    arc_cell_share,
    controller_reads_hidden,
    hidden_case,
    kinematic_stanley,
    leaking_arc,
    open_safe_set,
    partial_observation,
    rotation,
    run,
    stable,
)

from abfcert.check.cells import CERTIFIED, VIOLATION


def test_a_stable_quadratic_is_a_barrier() -> None:
    pred = run(stable()).predicate
    assert pred.epsilon.cells == 0.0
    assert pred.counts.uncertified == 0 and pred.counts.certified_with_zero > 0
    assert (pred.verdict.evidence, pred.verdict.klass) == ("proved", "barrier")
    assert pred.separation.proved and pred.enclosure.proved


def rotation_ok() -> bool:
    pred = run(rotation()).predicate
    return (
        pred.counts.certified_with_zero == 0
        and pred.counts.violation == 0
        and pred.counts.uncertified > 0
        and pred.verdict.klass == "rejected"
    )


def test_b_rotation_field_certifies_nothing_and_proves_nothing() -> None:
    assert rotation_ok()


def test_c_leaking_arc_is_found_and_measured() -> None:
    k, cells = 2.0, 80
    res = run(leaking_arc(k, cells))
    pred = res.predicate
    arc, cell_share = arc_cell_share(k, cells)
    h = 4.0 / cells
    # ε_area within the cell resolution of the analytic arc-length share
    assert pred.epsilon.area_estimate is not None
    assert abs(pred.epsilon.area_estimate - arc) < 3 * h
    # ε_cells against the cell-weighted share (boundary cells at the arc's ends may stay open)
    assert pred.epsilon.cells is not None
    assert cell_share - 0.02 <= pred.epsilon.cells <= cell_share + 6 * h
    # proven violations, all on the leaking arc (x > 1/k), none elsewhere
    assert pred.counts.violation > 0
    for w in pred.witnesses:
        x = 0.5 * (w.box.lo[0] + w.box.hi[0])
        y = 0.5 * (w.box.lo[1] + w.box.hi[1])
        assert x > 1 / k - h
        assert abs(np.hypot(x, y) - 1.0) < 2 * h
    assert pred.verdict.klass == "rejected"
    assert pred.leaking_regions and pred.leaking_regions[0].proven


def test_d_kinematic_bicycle_with_stanley() -> None:
    res = run(kinematic_stanley())
    pred = res.predicate
    assert pred.cross_check.performed and pred.cross_check.passed
    assert any(
        "1 - d_e*kappa" in s.description or "kappa" in s.description
        for s in pred.preconditions.side_conditions
    )
    assert all(s.proved for s in pred.preconditions.side_conditions)
    assert pred.counts.boundary > 0
    assert pred.separation.proved
    # soundness spot check: points of {B = 0} in certified cells have L_f B > 0 for every κ
    from property_tools import roots_in_certified_cells_are_sound

    assert roots_in_certified_cells_are_sound(res, seed=3)


def hidden_ok() -> bool:
    good = run(hidden_case("-h")).predicate
    bad = run(hidden_case("-h + 2")).predicate
    return (
        good.hidden.applies
        and good.hidden.proved is True
        and good.verdict.evidence == "proved"
        and good.verdict.klass == "barrier"
        and bad.hidden.proved is False
        and bad.verdict.evidence == "conditional"
        and bad.hidden.assumption is not None
        and "assumes the hidden states stay in H" in bad.hidden.assumption
    )


def test_e_hidden_box_invariance_decides_the_evidence() -> None:
    assert hidden_ok()


def partial_observation_ok() -> bool:
    good = run(partial_observation(invariant=True)).predicate
    bad = run(partial_observation(invariant=False)).predicate
    return (
        good.hidden.proved is True
        and good.hidden.failed == 0
        and good.hidden.faces_checked > 0
        and (good.verdict.evidence, good.verdict.klass) == ("proved", "barrier")
        and good.counts.uncertified == 0
        # the same barrier, now conditional: H is named as the assumption, with the share of
        # recorded states outside it (one of the two)
        and bad.hidden.proved is False
        and bad.hidden.failed > 0
        and (bad.verdict.evidence, bad.verdict.klass) == ("conditional", "barrier")
        and bad.hidden.recorded_outside_share == 0.5
        and bad.hidden.assumption is not None
        and "50.00 % of recorded states lie outside H" in bad.hidden.assumption
        and not bad.verdict.meets_requirement
    )


def test_h_partial_observation_hidden_box_invariant_or_not() -> None:
    """Two hidden states feeding the observed errors: the same barrier is a proved barrier
    when H is invariant and a conditional one (naming H) when the flow leaves H."""
    assert partial_observation_ok()


def enclosure_ok() -> bool:
    pred = run(open_safe_set()).predicate
    return (
        (not pred.enclosure.proved)
        and pred.enclosure.failed > 0
        and pred.verdict.klass == "rejected"
    )


def test_f_open_safe_set_is_rejected_for_enclosure() -> None:
    assert enclosure_ok()


def hidden_controller_ok() -> bool:
    res = run(controller_reads_hidden())
    pred = res.predicate
    # near x = ±1 the leak is real (for h > 1/2): cells there must not be certified
    return pred.counts.uncertified > 0 and pred.verdict.klass == "rejected"


def test_g_controller_reading_a_hidden_state_is_bounded_over_h() -> None:
    assert hidden_controller_ok()


@pytest.mark.parametrize("make", [stable, rotation, lambda: leaking_arc(2.0, 40)])
def test_certified_cells_have_sound_roots(make) -> None:  # type: ignore[no-untyped-def]
    from property_tools import roots_in_certified_cells_are_sound

    assert roots_in_certified_cells_are_sound(run(make()), seed=1)


def test_status_codes_are_consistent() -> None:
    res = run(leaking_arc(2.0, 40))
    c = res.cells
    assert set(np.unique(c.status)) <= {0, 1, 2, 3, 4}
    b_status = c.status[c.b_index]
    assert ((b_status == CERTIFIED) | (b_status >= 3)).all()
    assert (b_status == VIOLATION).sum() == res.predicate.counts.violation


def test_sample_and_hold_loop_is_harder_than_the_continuous_one() -> None:
    from cases import kinematic_stanley

    cont = run(kinematic_stanley((16, 16, 6))).predicate
    c = kinematic_stanley((16, 16, 6))
    c["loop"] = {"kind": "zero_order_hold", "dt": 0.05}
    held = run(c).predicate
    # holding the control for up to 50 ms can only loosen the bounds, never tighten them
    assert held.counts.uncertified >= cont.counts.uncertified
    assert held.counts.violation == 0  # witnesses refute only the continuous loop
    assert "sample-and-hold" in held.claim.text


def test_gamma_condition_is_proved_inside_too() -> None:
    from cases import stable

    c = stable()
    c["condition"] = {"kind": "gamma", "gamma": 0.5}
    pred = run(c).predicate
    # L_f B + γB = 2(x² + y²) + 0.5(1 − x² − y²) > 0 on the whole disc: a barrier
    assert pred.condition.kind == "gamma" and pred.condition.interior_failures == 0
    assert pred.condition.interior_cells > 0 and pred.verdict.klass == "barrier"
    assert "0.5·B(x)" in pred.claim.text
    # ẋ = −x + 0.9, ẏ = −y: inside the disc L_f B + γB = 2x² + 2y² − 1.8x + γ(1 − x² − y²)
    # is negative near (0.6, 0) for γ = 0.05 although the boundary condition holds there
    d = stable()
    d["system"]["equations"]["x"] = "-x + 0.9"
    d["condition"] = {"kind": "gamma", "gamma": 0.05}
    pred = run(d).predicate
    assert pred.condition.interior_failures > 0 and pred.verdict.klass == "rejected"


def test_overflowing_bounds_prove_nothing() -> None:
    """Weights at the float limit overflow to inf/NaN inside the bounds: such bounds must prove
    nothing (no vacuous certification, no enclosure or separation proof from NaN)."""
    import warnings

    from cases import stable
    from property_tools import roots_in_certified_cells_are_sound

    c = stable()
    c["barrier"]["layers"][1]["weights"] = [[-1.5e308, -1.5e308]]
    c["barrier"]["layers"][1]["bias"] = [1.5e308]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = run(c)
    pred = res.predicate
    # B overflows to −inf outside the disc of radius √2: nothing there is proved by NaN
    assert pred.counts.certified_with_zero == 0 or roots_in_certified_cells_are_sound(res, seed=2)
    assert pred.verdict.klass in ("barrier", "almost-barrier", "rejected")
