"""Closed-loop consistency on a small, fast configuration: every exit of the continuous loop
from {B ≥ 0} crosses an uncertified leaf of the checker's result."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

pytest.importorskip("sklearn")

import abfcert
from abfcert.api import build_settings
from abfcert.learn import candidate as cbuild
from abfcert.learn.consistency import Leaks, Loop, check_consistency, recorded_starts

from .helpers import box_barrier, linear_controller, small_instance

pytestmark = pytest.mark.learn
INSTANCE = small_instance((24, 24, 6))


@pytest.fixture(scope="module")
def checked() -> tuple[dict[str, Any], Any]:
    # a box-shaped barrier leaks where its faces meet the flow tangentially (θ_e ≈ 0 on the
    # d_e faces), so there are uncertified leaves and real exits to match
    cand = cbuild.build(INSTANCE, linear_controller(), box_barrier(shear=0.0))
    cert = abfcert.check(cbuild.to_bytes(cand), settings=build_settings(depth=1, workers=1))
    assert cert.predicate.counts.uncertified > 0
    return cand, cert.result


@pytest.mark.parametrize("mode", ["worst", "random"])
def test_every_exit_crosses_an_uncertified_leaf(
    checked: tuple[dict[str, Any], Any], mode: str
) -> None:
    cand, result = checked
    c = check_consistency(cand, result, INSTANCE, n=200, duration=2.0, dt=0.02, mode=mode, seed=1)
    assert c.trajectories >= 200
    assert len(c.exits) > 0, "the configuration must produce exits, or the test proves nothing"
    assert c.consistent, [e for e in c.exits if not e.in_uncertified_leaf][:3]
    for e in c.exits:  # crossings are on B = 0 and the loop really points outwards there
        assert e.lie <= 1e-6


def test_the_check_can_fail(
    checked: tuple[dict[str, Any], Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    """With the uncertified leaves hidden, the same exits are reported as inconsistent."""
    cand, result = checked
    monkeypatch.setattr(Leaks, "containing", lambda self, x, tol: np.empty(0, np.int64))
    c = check_consistency(
        cand, result, INSTANCE, n=200, duration=1.0, dt=0.02, mode="worst", seed=1
    )
    assert c.exits and not c.consistent


def test_a_certificates_decisions_stand_in_for_the_leaves(
    checked: tuple[dict[str, Any], Any],
) -> None:
    """From the signed decisions alone (a check too long to repeat): the uncertified cells
    are the result's, each leaf inside its cell's box, and the loop stays consistent."""
    cand, result = checked
    cert = abfcert.check(cbuild.to_bytes(cand), settings=build_settings(depth=1, workers=1))
    from_cert, from_leaves = Leaks.from_certificate(cert.predicate), Leaks.from_result(result)
    assert np.array_equal(from_cert.cells, from_leaves.cells)
    assert np.all(from_cert.lo <= from_leaves.lo) and np.all(from_leaves.hi <= from_cert.hi)
    c = check_consistency(
        cand, None, INSTANCE, n=200, duration=2.0, dt=0.02, mode="worst", seed=1, leaks=from_cert
    )
    assert c.exits and c.consistent


def test_partial_observation_exits_record_the_hidden_state() -> None:
    """The dynamic loop on full states: starts in {B ≥ 0} with hidden states from H, every exit
    through an uncertified leaf or with the hidden state outside H."""
    from dataclasses import replace

    from abfcert.learn.instance import DYNAMIC

    from .helpers import dynamic_linear_controller

    inst = replace(DYNAMIC, grid=(30, 30))
    barrier = box_barrier(half=(1.6, 0.4, 1.0))
    barrier["inputs"] = barrier["inputs"][:2]
    first = barrier["layers"][0]
    keep = [i for i, row in enumerate(first["weights"]) if row[2] == 0.0]
    barrier["layers"][0] = {
        "weights": [first["weights"][i][:2] for i in keep],
        "bias": [first["bias"][i] for i in keep],
        "activation": "tanh",
    }
    barrier["layers"][1] = {
        "weights": [[-0.5] * len(keep)],
        "bias": [0.5 - 0.5 * len(keep)],
        "activation": "identity",
    }
    rng = np.random.default_rng(4)
    recorded = rng.uniform([-2.5, -0.8, 9.0, -0.3, -0.2], [2.5, 0.8, 11.0, 0.3, 0.2], (3000, 5))
    cand = cbuild.build(
        inst,
        dynamic_linear_controller(),
        barrier,
        hidden=([9.0, -0.3, -0.2], [11.0, 0.3, 0.2]),
        full_states=recorded,
    )
    # starts at recorded states: rows of the recorded set, in {B ≥ 0}, half nearest the level
    loop = Loop(cand, inst)
    x = recorded_starts(np.random.default_rng(0), loop, cand, 100)
    rows = {tuple(r) for r in np.array(cand["samples"]["full_states"]["points"])}
    assert x.shape == (100, 5) and all(tuple(r) in rows for r in x)
    b, b_all = loop.b(x), loop.b(recorded)
    assert b.min() >= 0 and np.array_equal(
        x, recorded_starts(np.random.default_rng(0), loop, cand, 100)
    )
    assert np.median(b[:50]) < np.quantile(b_all[b_all >= 0], 0.1) < np.median(b[50:])
    bare = {**cand, "samples": {}}
    with pytest.raises(ValueError, match="full_states"):
        recorded_starts(np.random.default_rng(0), loop, bare, 10)
    leaks = Leaks.from_result(
        abfcert.check(cbuild.to_bytes(cand), settings=build_settings(depth=0, workers=1)).result
    )
    rec = check_consistency(
        cand, None, inst, n=100, duration=0.5, dt=0.02, leaks=leaks, starts="recorded"
    )
    assert rec.trajectories == 100
    with pytest.raises(ValueError, match="starts must be"):
        check_consistency(cand, None, inst, n=4, leaks=leaks, starts="Recorded")
    res = abfcert.check(cbuild.to_bytes(cand), settings=build_settings(depth=0, workers=1))
    c = check_consistency(cand, res.result, inst, n=200, duration=1.0, dt=0.02, mode="worst")
    assert c.trajectories == 200 and c.exits
    assert c.consistent
    assert all(len(e.point) == 2 and len(e.hidden) == 3 for e in c.exits)
    s = c.summary()
    assert "exits_with_hidden_outside_box" in s and "trajectories_hidden_left_box" in s
