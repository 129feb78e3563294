"""The search for an invariant hidden box runs the checker's own face proofs."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "check"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cases import partial_observation

from abfcert.learn.hiddensearch import face_report, grow_box, with_box
from abfcert.learn.instance import Instance

pytestmark = pytest.mark.learn
TOY = Instance(
    name="toy",
    model_name="custom",
    states=("x", "y", "w", "r"),
    dims=("x", "y"),
    domain_lo=(-2.0, -2.0),
    domain_hi=(2.0, 2.0),
    bounds_lo=(-2.0, -2.0, -3.0, -3.0),
    bounds_hi=(2.0, 2.0, 3.0, 3.0),
)


def test_face_report_names_the_failing_face() -> None:
    good = face_report(with_box(partial_observation(True, 20), np.full(2, -1.0), np.ones(2)))
    bad = face_report(with_box(partial_observation(False, 20), np.full(2, -1.0), np.ones(2)))
    assert good.proved and good.cells > 0
    assert not bad.proved and bad.failed["w hi"] > 0
    assert bad.failed["r hi"] == bad.failed["r lo"] == 0


def test_growing_the_box_closes_it_when_the_flow_restores() -> None:
    """ẇ = −w + 0.5x + 0.8r leaves [−1, 1] at w = ±1 (with x, r at the same sign's end); on
    w = ±1.5 (|r| ≤ 1, |x| ≲ 1.05) it points in: pushed out by a quarter of the width once,
    both w faces are proved, and the r faces (proved from the start) do not move."""
    g = grow_box(TOY, partial_observation(False, 20), step=0.25, max_iter=4)
    first, last = g.history[0], g.last
    assert first.failed["w hi"] and first.failed["w lo"] and not first.failed["r hi"]
    assert last.proved and len(g.history) == 2
    assert last.lo == [-1.5, -1.0] and last.hi == [1.5, 1.0]
