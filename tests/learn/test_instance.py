"""The per-system instance: the kinematic row is exactly what it was (its shipped candidate is
rebuilt byte for byte from the generalised description), the dynamic row is the issue's."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from abfcert.learn import candidate as cbuild
from abfcert.learn.instance import DYNAMIC, KINEMATIC, Instance
from abfcert.learn.policy import controller
from abfcert.learn.synthesis import Synthesizer

pytestmark = pytest.mark.learn
SHIPPED = Path(__file__).resolve().parents[2] / "certificates" / "kinematic" / "candidate.json"


def test_kinematic_blocks_are_the_shipped_candidates() -> None:
    doc = json.loads(SHIPPED.read_text())
    assert KINEMATIC.system_block() == doc["system"]
    for key, value in KINEMATIC.sets_block().items():
        assert value == doc[key], key
    assert "hidden" not in doc and not KINEMATIC.hidden
    assert KINEMATIC.lo.tolist() == KINEMATIC.state_lo.tolist() == [-3.0, -1.0, 24.0]
    assert KINEMATIC.hi.tolist() == KINEMATIC.state_hi.tolist() == [3.0, 1.0, 36.0]
    assert KINEMATIC.policy_offsets() == (0.0, 0.0, 30.0)
    assert Instance(grid=(30, 30, 8)).system_block() == doc["system"]


def test_the_builder_reproduces_the_shipped_kinematic_candidate_bytes() -> None:
    data = SHIPPED.read_bytes()
    doc = json.loads(data)
    prov = {k: v for k, v in doc["provenance"].items() if k not in ("created_by", "created_at")}
    holdout = np.array(doc["samples"]["safe_holdout"]["points"])
    cand = cbuild.build(
        KINEMATIC, doc["controller"], doc["barrier"], holdout=holdout, provenance=prov
    )
    cand["provenance"]["created_at"] = doc["provenance"]["created_at"]
    cand["claims"] = doc["claims"]
    assert cbuild.to_bytes(cand) == data


def test_kinematic_policy_ignores_the_curvature_and_the_dynamic_one_needs_it() -> None:
    doc = json.loads(SHIPPED.read_text())
    pol = controller(doc["controller"])
    x = np.random.default_rng(0).uniform(KINEMATIC.lo, KINEMATIC.hi, size=(50, 3))
    assert np.array_equal(pol(x), pol(x, np.full((50, 1), 0.01)))
    block = {**doc["controller"]}
    block["inputs"] = [
        *[
            {"source": s, "offset": 10.0 if s == "v_x" else 0.0, "scale": 1.0}
            for s in ("d_e", "theta_e", "v_x", "v_y", "r", "kappa")
        ]
    ]
    block["layers"] = [
        {
            "weights": [[0, 0, 0, 0, 0, 1.0], [1.0, 0, 0, 0, 0, 0]],
            "bias": [0, 0],
            "activation": "identity",
        }
    ]
    dyn = controller(block, DYNAMIC)
    xs = np.zeros((2, 5))
    with pytest.raises(ValueError, match="curvature"):
        dyn(xs)
    u = dyn(xs, np.array([[0.0], [0.3]]))
    assert u[1, 0] == pytest.approx(-3.0 + (np.tanh(0.3) + 1.0) * 3.0)


def test_dynamic_instance_is_the_issues() -> None:
    d = DYNAMIC
    assert d.states == ("d_e", "theta_e", "v_x", "v_y", "r") and d.dims == ("d_e", "theta_e")
    assert d.hidden == ("v_x", "v_y", "r") and d.grid == (150, 150)
    assert d.kappa == (-0.02, 0.02) and d.target_speed == 10.0 and d.dt == 0.01
    assert dict(d.parameters) == {
        "L": 4.35,
        "m": 1600.0,
        "I_z": 7500.0,
        "l_f": 2.175,
        "l_r": 2.175,
        "c_f": 2e4,
        "c_r": 2e4,
    }
    sets = d.sets_block()
    assert sets["initial"] == [{"dims": ["d_e", "theta_e"], "lo": [-1.0, -0.2], "hi": [1.0, 0.2]}]
    assert sets["unsafe"][0] == {"dims": ["d_e"], "lo": [2.5], "hi": [3.0]}
    assert d.initial_lo[2:] == (9.0, -0.2, -0.1) and d.initial_hi[2:] == (11.0, 0.2, 0.1)
    x = np.array([[0.0, 0.0, 10.0, 0.0, 0.0], [0.0, 0.0, 5.9, 0.0, 0.0], [2.6, 0, 10, 0, 0]])
    assert d.in_domain(x).tolist() == [True, False, True]
    assert d.unsafe(x).tolist() == [False, False, True]
    assert d.policy_offsets() == (0.0, 0.0, 10.0, 0.0, 0.0, 0.0) and d.reads_kappa


def test_nearest_neighbour_synthesis_keeps_the_observation() -> None:
    rec = np.array([[0.0, 0.0, 10.0, 0.1, 0.2], [2.0, 0.5, 11.0, -0.3, -0.1]])
    s = Synthesizer(DYNAMIC, rec)
    obs = np.array([[0.2, 0.05], [1.7, 0.6]])
    full = s.full(obs)
    assert np.array_equal(full[:, :2], obs)
    assert np.array_equal(full[:, 2:], rec[:, 2:])
    # distances are domain-normalised: 0.3 m in d_e (of 6) is nearer than 0.2 rad (of 2)
    far = s.full(np.array([[1.0, 0.0]]))  # normalised distance 1/6 to rec[0], (1/6, 1/4) to rec[1]
    assert np.array_equal(far[0, 2:], rec[0, 2:])
    x = np.random.default_rng(1).uniform(KINEMATIC.lo, KINEMATIC.hi, size=(5, 3))
    assert Synthesizer(KINEMATIC, x).full(x) is x  # every state observed: the identity
