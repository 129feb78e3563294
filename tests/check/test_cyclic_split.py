"""The cyclic refinement (``Settings.split = "cyclic"``): a leaf is halved along one dimension
a level, the dimensions in turn. It must tile exactly, reach the same known answers as the
2^d split, record itself in the certificate, and recheck."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np
import pytest
from builders import to_bytes
from cases import ball, leaking_arc, run
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from abfcert.check.grid import split, split_along
from abfcert.cli.main import cli


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 5),
    st.integers(0, 4),
    st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=10, max_size=10),
)
def test_halves_tile_the_box(d: int, axis: int, corners: list[float]) -> None:
    axis %= d
    a, b = np.array(corners[:d]), np.array(corners[5 : 5 + d])
    lo, hi = np.minimum(a, b)[None, :], np.maximum(a, b)[None, :]
    c_lo, c_hi, real = split_along(lo, hi, axis)
    assert c_lo.shape == (2, d) and real[0]
    others = [k for k in range(d) if k != axis]
    assert (c_lo[:, others] == lo[:, others]).all() and (c_hi[:, others] == hi[:, others]).all()
    assert c_lo[0, axis] == lo[0, axis] and c_hi[1, axis] == hi[0, axis]
    assert c_hi[0, axis] == c_lo[1, axis]  # one shared midpoint: no gap, no overlap
    assert lo[0, axis] <= c_hi[0, axis] <= hi[0, axis]
    halved = c_hi[:, axis] > c_lo[:, axis]
    if lo[0, axis] < hi[0, axis] and not halved.all():
        assert np.nextafter(lo[0, axis], np.inf) == hi[0, axis]  # only adjacent floats
    # the genuine halves tile the box: the lower one is all of it when it cannot be split
    assert real[1] == (c_lo[1, axis] < c_hi[1, axis]) or lo[0, axis] == hi[0, axis]
    if not real[1]:
        assert c_lo[0, axis] == lo[0, axis] and c_hi[0, axis] == hi[0, axis]


def test_an_unsplittable_dimension_gives_a_degenerate_upper_half() -> None:
    lo = np.array([[1.0, 0.0]])
    hi = np.array([[np.nextafter(1.0, 2.0), 1.0]])
    c_lo, c_hi, real = split_along(lo, hi, 0)
    assert real.tolist() == [True, False]
    assert c_lo[0].tolist() == lo[0].tolist() and c_hi[0].tolist() == hi[0].tolist()


def test_a_flat_box_keeps_one_genuine_child_per_split() -> None:
    """A box flat in a dimension (a face of a set: lo = hi) cannot be split there; its lower
    half is the whole of it and stays genuine. (Until the tenth session both were dropped as
    degenerate, and bisection called every such box proved once its first bound failed.)"""
    lo, hi = np.array([[0.6, -1.5]]), np.array([[0.6, 0.0]])
    c_lo, c_hi, real = split_along(lo, hi, 0)
    assert real.tolist() == [True, False] and (c_lo[0] == lo[0]).all() and (c_hi[0] == hi[0]).all()
    c_lo, c_hi, real = split(lo, hi)  # children: (lower, lower), (upper, lower), ...
    assert real.tolist() == [True, False, True, False]
    kept_lo, kept_hi = c_lo[real], c_hi[real]
    assert (kept_lo[:, 0] == 0.6).all() and (kept_hi[:, 0] == 0.6).all()
    assert kept_lo[:, 1].min() == -1.5 and kept_hi[:, 1].max() == 0.0  # they tile it


def test_the_leaking_arc_gets_the_same_answer() -> None:
    a = run(leaking_arc(), depth=6)
    b = run(leaking_arc(), depth=6, split="cyclic")
    pa, pb = a.predicate, b.predicate
    assert (pb.verdict.evidence, pb.verdict.klass) == (pa.verdict.evidence, pa.verdict.klass)
    assert pb.settings.split == "cyclic" and pa.settings.split == "all"
    assert pb.counts.violation > 0
    assert pb.epsilon.area_estimate is not None and pa.epsilon.area_estimate is not None
    assert abs(pb.epsilon.area_estimate - 1 / 3) < 0.05  # the arc |φ| < π/3 leaks


@pytest.mark.parametrize("n", [4, 5])
def test_the_stable_ball_is_proved_either_way(n: int) -> None:
    a = run(ball(n, 8), depth=2)
    b = run(ball(n, 8), depth=2, split="cyclic")
    for r in (a, b):
        assert (r.predicate.verdict.evidence, r.predicate.verdict.klass) == ("proved", "barrier")
        assert r.predicate.counts.uncertified == 0


def test_a_cyclic_certificate_rechecks(tmp_path: Path) -> None:
    cand = tmp_path / "c.json"
    cand.write_bytes(to_bytes(leaking_arc(cells=40)))
    cert = tmp_path / "c.cert.json"
    runner = CliRunner()
    args = ["check", str(cand), "-o", str(cert), "--workers", "1", "--quiet"]
    res = runner.invoke(cli, [*args, "--split", "cyclic", "--require", "estimated rejected"])
    assert res.exit_code == 0, res.output
    statement = json.loads(base64.b64decode(json.loads(cert.read_bytes())["payload"]))
    assert statement["predicate"]["settings"]["split"] == "cyclic"
    res = runner.invoke(cli, ["verify", str(cert), "--candidate", str(cand), "--recheck"])
    assert res.exit_code == 0, res.output
    res = runner.invoke(cli, [*args, "--split", "halves"])
    assert res.exit_code == 2 and "halves" in res.output


def test_the_learners_refined_quick_check_finds_the_leak() -> None:
    """4-D drifting ball: no boundary cell certifies unrefined at this resolution; the refined
    sample certifies some, scales ε down by what it certified, and returns counterexamples on
    the leaking cap (x_0 > 1/k) only."""
    from abfcert.learn.quickcheck import QuickChecker

    n, cells, k = 4, 6, 2.0
    cand = ball(n, cells, k)
    data, block = to_bytes(cand), cand["barrier"]
    lo, hi = np.full(n, -1.5), np.full(n, 1.5)
    plain = QuickChecker(lo, hi, (cells,) * n, workers=1).run(data, block)
    refined = QuickChecker(lo, hi, (cells,) * n, workers=1, refine_sample=10_000, refine_leaves=256)
    q = refined.run(data, block)
    assert plain.uncertified > 0 and 0 < q.uncertified < plain.uncertified
    assert q.epsilon is not None and plain.epsilon is not None and q.epsilon < plain.epsilon
    assert q.counterexamples.shape[0] > 0 and q.counterexamples.shape[1] == n
    assert (q.counterexamples[:, 0] > 1.0 / k - 3.0 / cells).all()


def test_the_refined_estimate_is_the_checks_epsilon_when_every_open_cell_is_sampled() -> None:
    """ε counts the cells with a proven zero or a failure; refinement certifies cells with and
    without a zero, so the estimate must add only the first kind to the denominator. With every
    open cell in the sample and the same split and budget it is the full check's ε exactly."""
    import abfcert
    from abfcert.api import build_settings
    from abfcert.learn.quickcheck import QuickChecker

    n, cells, k = 4, 6, 2.0
    cand = ball(n, cells, k)
    data, block = to_bytes(cand), cand["barrier"]
    lo, hi = np.full(n, -1.5), np.full(n, 1.5)
    qc = QuickChecker(lo, hi, (cells,) * n, workers=1, refine_sample=10_000, refine_leaves=256)
    q = qc.run(data, block)
    full = abfcert.check(
        data, settings=build_settings(split="cyclic", max_leaves_per_cell=256, workers=1)
    ).predicate
    assert full.counts.certified > full.counts.certified_with_zero  # both kinds occur
    assert q.uncertified == full.counts.uncertified
    assert q.certified_with_zero == full.counts.certified_with_zero
    assert q.epsilon == pytest.approx(full.epsilon.cells, abs=1e-12)


def test_worst_sign_counterexamples_are_where_b_is_wrong() -> None:
    """B = tanh(4(x₀ + 0.8)) − tanh(4(x₀ − 0.8)) − 1 (a tanh barrier, the learner's kind), and
    an initial box reaching past its zero level at x₀ ≈ ±0.8. The plain pick returns every
    failing cell's centre; ``worst_signs`` returns that many points, worst first, each where
    B < 0, at least as wrong as the centres and inside the box itself (the part of the cell
    where the check prescribes B ≥ 0), and counts the cells where B is wrong at a point."""
    from abfcert.learn.quickcheck import QuickChecker

    n, cells, k, a = 4, 8, 4.0, 0.8
    cand = ball(n, cells)
    w1 = [[k] + [0.0] * (n - 1), [k] + [0.0] * (n - 1)]
    cand["barrier"] = {
        "inputs": [{"source": f"x{i}", "offset": 0.0, "scale": 1.0} for i in range(n)],
        "layers": [
            {"weights": w1, "bias": [k * a, -k * a], "activation": "tanh"},
            {"weights": [[1.0, -1.0]], "bias": [-1.0], "activation": "identity"},
        ],
    }
    box = (np.array([-1.0] + [-0.7] * (n - 1)), np.array([1.0] + [0.7] * (n - 1)))
    data, block = to_bytes(cand), cand["barrier"]
    lo, hi = np.full(n, -1.5), np.full(n, 1.5)

    wrong: dict[int, tuple[int, int] | None] = {}

    def safe_side(worst: int) -> np.ndarray:
        qc = QuickChecker(lo, hi, (cells,) * n, workers=1, worst_signs=worst)
        qc.set_cells([], [box])
        q = qc.run(data, block)
        wrong[worst] = q.sign_wrong
        return q.must_be_safe

    def b(x: np.ndarray) -> np.ndarray:
        return np.tanh(k * (x[:, 0] + a)) - np.tanh(k * (x[:, 0] - a)) - 1.0  # type: ignore[no-any-return]

    plain, worst = safe_side(0), safe_side(40)
    assert plain.shape[0] == 2 * 4 ** (n - 1)  # the cells at 0.75 ≤ |x₀| ≤ 1.125
    assert worst.shape[0] == 40 and (b(worst) < 0).all()
    assert (np.diff(b(worst)) >= 0).all()  # most wrong first
    assert b(worst).max() < b(plain).min() < 0  # deeper into the wrong side than any centre
    assert ((worst >= box[0]) & (worst <= box[1])).all()  # in the box, not only its cells
    # the centre of each failing cell's part of the box, x₀ = ±0.875, already has B < 0; on
    # the faces x_i = ±1.5 (i > 0) B > 0 wherever |x₀| < 0.8, against the enclosure rule
    assert wrong[0] is None and wrong[40] is not None
    assert wrong[40][1] == plain.shape[0] and wrong[40][0] > 0
    # every failing cell's most wrong point: the count is exactly that of wrong-signed ones,
    # fewer than the failing cells (most fail by the bound's looseness only)
    qc = QuickChecker(lo, hi, (cells,) * n, workers=1, worst_signs=10**6)
    qc.set_cells([], [box])
    q = qc.run(data, block)
    neg_wrong = int((b(q.must_be_unsafe) >= 0).sum())
    assert q.sign_wrong == (neg_wrong, int((b(q.must_be_safe) < 0).sum()))
    assert 0 < neg_wrong < q.must_be_unsafe.shape[0]
