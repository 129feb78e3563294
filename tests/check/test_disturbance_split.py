"""Refinement that splits the disturbances too (``Settings.split_disturbances``).

A policy that reads a disturbance makes the Lie bound's width over W part of every leaf's
width, however small the leaf: the interval bound loses the correlation between the
disturbance's two paths (into f directly and through the controls), and a relaxation of the
policy over W never tightens. Splitting W as one more axis shrinks that part with the leaf.
The children must tile state × W exactly, the known answers must come out (a cancellation
only the split can prove; a leak only at W's ends that it must not hide), and a problem
without a splittable disturbance must be decided exactly as before."""

from __future__ import annotations

import base64
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from builders import custom_candidate, quadratic_barrier, to_bytes
from cases import leaking_arc, run, stable
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from abfcert.check.grid import Grid
from abfcert.check.refine import split_leaves
from abfcert.check.settings import Settings
from abfcert.check.status import CERTIFIED
from abfcert.cli.main import cli
from abfcert.schema.certificate import SettingsRecord


def _disturbed(x_rate: str, law: str = "0", w: tuple[float, float] = (-1.0, 1.0)) -> dict[str, Any]:
    """ẋ = x_rate, ẏ = −y with B = 1 − x² − y², one control u = law and one disturbance w."""
    return custom_candidate(
        equations={"x": x_rate, "y": "-y"},
        states=["x", "y"],
        barrier=quadratic_barrier(["x", "y"]),
        domain=([-2.0, -2.0], [2.0, 2.0]),
        cells=[40, 40],
        unsafe=[{"dims": ["x"], "lo": [1.5], "hi": [2.0]}],
        initial=[{"dims": ["x", "y"], "lo": [-0.2, -0.2], "hi": [0.2, 0.2]}],
        controls=[{"name": "u", "lo": -1.0, "hi": 1.0}],
        laws={"u": law},
        disturbances=[{"name": "w", "lo": w[0], "hi": w[1]}],
    )


def _cancelling() -> dict[str, Any]:
    """ẋ = −x + 2w − 2u with u = w: ẋ = −x exactly, so L_f B = 2(x² + y²) > 0 on the circle;
    over the whole of W the interval bound has 2w − 2u ∈ [−4, 4] and fails for |x| > 1/4."""
    return _disturbed("-x + 2*w - 2*u", law="w")


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 4),
    st.integers(1, 2),
    st.integers(1, 12),
    st.sampled_from(["all", "cyclic"]),
    st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=12, max_size=12),
)
def test_the_children_tile_state_times_w(
    d: int, q: int, level: int, split: str, corners: list[float]
) -> None:
    a, b = np.array(corners[: d + q]), np.array(corners[6 : 6 + d + q])
    lo, hi = np.minimum(a, b)[None, :], np.maximum(a, b)[None, :]
    cols = np.arange(q)
    s = Settings(split=split, split_disturbances=True, workers=1)  # type: ignore[arg-type]
    c_lo, c_hi, w_lo, w_hi, genuine = split_leaves(
        s, lo[:, :d], hi[:, :d], lo[:, d:], hi[:, d:], cols, level
    )
    box_lo, box_hi = np.hstack([c_lo, w_lo]), np.hstack([c_hi, w_hi])
    assert ((box_lo >= lo) & (box_hi <= hi)).all()
    real = (box_hi > box_lo).all(axis=1)
    if (hi > lo).all() and real.all():  # every axis halved: the volumes add up exactly
        vol = np.prod(box_hi - box_lo, axis=1).sum()
        assert vol == pytest.approx(float(np.prod(hi - lo)), rel=1e-9)
    rng = np.random.default_rng(level)
    pts = lo + rng.uniform(size=(200, d + q)) * (hi - lo)
    g_lo, g_hi = box_lo[genuine], box_hi[genuine]
    inside = ((pts[:, None, :] >= g_lo[None]) & (pts[:, None, :] <= g_hi[None])).all(axis=2)
    assert inside.any(axis=1).all()  # the genuine children leave no gap


def test_a_cancellation_only_the_split_proves() -> None:
    plain = run(_cancelling(), depth=8)
    split = run(_cancelling(), depth=8, split_disturbances=True)
    assert plain.predicate.counts.uncertified > 0.5 * plain.predicate.counts.boundary
    pr = split.predicate
    assert (pr.verdict.evidence, pr.verdict.klass) == ("proved", "barrier")
    assert pr.counts.uncertified == 0 and pr.settings.split_disturbances


@pytest.mark.parametrize("split", ["all", "cyclic"])
def test_a_leak_at_the_ends_of_w_is_not_hidden(split: str) -> None:
    """ẋ = −x + 2w²: on the circle L_f B = 2 − 4w²x, so it leaks for w = ±1 exactly where the
    leaking arc does (x > 1/2), and nowhere for |w| < 1/√2. No cell wholly in x > 1/2 may
    certify, violations are proved there, and the leak's area share is the arc's third."""
    r = run(_disturbed("-x + 2*w**2"), depth=6, split=split, split_disturbances=True)
    arc = run(leaking_arc(cells=40), depth=6, split=split)
    pr = r.predicate
    assert pr.counts.violation > 0 and pr.counts.uncertified >= arc.predicate.counts.violation
    c = r.cells
    ok = c.status[c.b_index] == CERTIFIED
    box_lo, _ = Grid.build([-2.0, -2.0], [2.0, 2.0], (40, 40)).boxes(c.b_index)
    leaking = (box_lo[:, 0] > 0.5) & c.zero  # a zero of B in the cell, and x > 1/2 all over it
    assert leaking.sum() > 5 and not (ok & leaking).any()
    assert pr.epsilon.area_estimate is not None
    assert abs(pr.epsilon.area_estimate - 1 / 3) < 0.06


def test_without_a_splittable_disturbance_nothing_changes() -> None:
    for cand in (stable(), leaking_arc(cells=40), _disturbed("-x + 2*w**2", w=(0.5, 0.5))):
        a = run(cand, depth=6).predicate
        b = run(cand, depth=6, split_disturbances=True).predicate
        assert a.counts == b.counts and a.epsilon == b.epsilon
        assert a.refinement == b.refinement


def test_the_sample_and_hold_loop_is_not_split() -> None:
    """There the held control read W at the last sample and the hold period integrates f over
    all of W: narrowing either to the current disturbance's piece would be unsound."""
    cand = _cancelling()
    cand["loop"] = {"kind": "zero_order_hold", "dt": 0.01}
    a = run(cand, depth=4).predicate
    b = run(cand, depth=4, split_disturbances=True).predicate
    assert a.counts == b.counts and a.refinement == b.refinement
    assert a.counts.uncertified > 0


def test_it_is_recorded_and_rechecks(tmp_path: Path) -> None:
    cand = tmp_path / "c.json"
    cand.write_bytes(to_bytes(_cancelling()))
    cert = tmp_path / "c.cert.json"
    runner = CliRunner()
    args = ["check", str(cand), "-o", str(cert), "--workers", "1", "--quiet"]
    res = runner.invoke(cli, [*args, "--split-disturbances"])
    assert res.exit_code == 0, res.output
    statement = json.loads(base64.b64decode(json.loads(cert.read_bytes())["payload"]))
    assert statement["predicate"]["settings"]["split_disturbances"] is True
    res = runner.invoke(cli, ["verify", str(cert), "--candidate", str(cand), "--recheck"])
    assert res.exit_code == 0, res.output
    res = runner.invoke(cli, [*args])  # without the split the same candidate is rejected
    assert res.exit_code != 0


def test_a_certificate_from_before_reads_as_not_split() -> None:
    rec = json.loads(
        base64.b64decode(
            json.loads(Path("certificates/dynamic-5d/interval.cert.json").read_bytes())["payload"]
        )
    )["predicate"]["settings"]
    rec.pop("split_disturbances", None)
    assert SettingsRecord.model_validate(rec).split_disturbances is False
