"""The TORCS row's pipeline on real TORCS at toy size (skipped without TORCS, outside CI)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from abfcert.learn.instance import TORCS
from abfcert.learn.presets import torcs_barrier
from abfcert.torcs.barrier import RowConfig, run_row
from abfcert.torcs.perturbed import NOISE

pytestmark = pytest.mark.torcs

POLICY_JSON = Path(__file__).resolve().parents[2] / "certificates" / "torcs" / "policy.json"


def test_toy_row_on_torcs(tmp_path: Path) -> None:
    block = json.loads(POLICY_JSON.read_text())
    short = replace(RowConfig().train, starts=2, steps=900, transient=300, recover=150)
    row = RowConfig(
        train=short,
        holdout=replace(short, starts=1, seed=1, offset=0.5),
        transient_skip=100,
        per_bin=4,
        mode="state",  # the final estimate places TORCS at every query
    )
    cfg = replace(torcs_barrier(0, toy=True), max_rounds=1)
    out = run_row(
        block,
        cfg,
        row,
        tmp_path / "run",
        keep_transitions=tmp_path / "t.json",
        base=replace(TORCS, grid=(30, 30)),
        say=lambda _: None,
    )
    rec = out.source.rec
    assert rec.simulator_steps == rec.run.size and (rec.phase == NOISE).any()
    # only the policy's own steps after the start from rest are the loop's transitions
    assert out.source.x0.shape[0] < int((rec.phase != NOISE).sum())
    lo, hi = np.array(out.instance.initial_lo[:2]), np.array(out.instance.initial_hi[:2])
    assert (lo < 0).all() and (hi > 0).all() and (hi - lo < [1.0, 0.2]).all()
    p = out.run.final_sampled.predicate
    assert p.counts.boundary > 0 and p.sampled is not None
    answers = json.loads((tmp_path / "t.json").read_text())
    assert answers["exact"] is True and len(answers["state"]) > 0
    assert answers["dt"] == 0.002 and out.instance.dt == 0.002  # one physics step
    # the recorded data are reused: a second call does not drive TORCS again
    again = run_row(block, cfg, row, tmp_path / "run", base=replace(TORCS, grid=(30, 30)))
    np.testing.assert_array_equal(again.source.x0, out.source.x0)
