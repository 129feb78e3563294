"""The affine-arithmetic Lie bound (``Settings.lie_bound = "affine"``, :mod:`abfcert.check.lie_form`).

It must contain L_f B at every point of a leaf (checked on the shipped 5-D candidate: a ReLU
policy through CROWN's linear bounds, a tanh barrier, the dynamic bicycle), only ever tighten
the interval bound it is intersected with, decide at least the cells the interval bound
decides, be recorded in the certificate and recheck. A mutation (the policy's relaxation gap
dropped) must be caught by the containment check.
"""

from __future__ import annotations

import base64
import json
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from builders import to_bytes
from cases import kinematic_stanley, run
from click.testing import CliRunner

from abfcert.check import lie_form
from abfcert.check.bounds import leaf_bounds, variable_boxes
from abfcert.check.problem import Problem, compile_candidate
from abfcert.check.witness import lie_points
from abfcert.cli.main import cli
from abfcert.interval import affine_form as af
from abfcert.interval.core import Interval
from abfcert.schema import load_candidate

ROOT = Path(__file__).resolve().parents[2]
FIVE_D = ROOT / "certificates" / "dynamic-5d" / "candidate.json"


@cache
def _five_d() -> Problem:
    return compile_candidate(load_candidate(FIVE_D.read_bytes()))


def _leaves(p: Problem, n: int, shrink: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` leaves of ``shrink`` × a base cell around the zero level, at random."""
    rng = np.random.default_rng(seed)
    c = p.candidate
    lo_d, hi_d = np.array(c.domain.lo), np.array(c.domain.hi)
    w = (hi_d - lo_d) / np.array(c.grid.cells) * shrink
    x = rng.uniform(lo_d + w, hi_d - w, size=(40 * n, lo_d.size))
    b = p.barrier.points(x)
    near = np.argsort(np.abs(b))[:n]
    lo = x[near] - w * rng.random((n, lo_d.size))
    return lo, lo + w


def _point_lie(p: Problem, x: np.ndarray, kappa: float) -> np.ndarray:
    """Float L_f B at the points, κ fixed (the witness search's own evaluation)."""
    fixed = np.broadcast_to(p.var_lo, (x.shape[0], p.var_lo.size)).copy()
    fixed[:, list(p.disturbance_columns)] = kappa
    return lie_points(p, x, fixed)  # type: ignore[no-any-return]


def _misses(
    p: Problem, lo: np.ndarray, hi: np.ndarray, bound: tuple[np.ndarray, np.ndarray]
) -> int:
    """Sampled points (corners of κ included) whose float L_f B lies outside the bound by more
    than its own float error could explain (1e-9 relative)."""
    rng = np.random.default_rng(7)
    misses = 0
    for kappa in (-0.02, 0.0, 0.02):
        for _ in range(8):
            x = lo + (hi - lo) * rng.random(lo.shape)
            v = _point_lie(p, x, kappa)
            tol = 1e-9 * (1.0 + np.abs(v))
            misses += int(((v < bound[0] - tol) | (v > bound[1] + tol)).sum())
    return misses


@pytest.mark.parametrize("shrink", [1.0, 0.25, 0.0625])
def test_the_form_contains_the_lie_derivative_on_5d_leaves(shrink: float) -> None:
    p = _five_d()
    assert lie_form.supported(p)
    lo, hi = _leaves(p, 256, shrink, seed=int(shrink * 16))
    v_lo, v_hi = variable_boxes(p, lo, hi)
    bound = lie_form.lie_bounds(p, v_lo, v_hi)
    assert bound is not None and np.isfinite(bound[0]).all()
    assert _misses(p, lo, hi, bound) == 0
    both = leaf_bounds(p, lo, hi, lie="affine")
    plain = leaf_bounds(p, lo, hi)
    assert (both.lie_lo >= plain.lie_lo).all() and (both.lie_hi <= plain.lie_hi).all()
    assert _misses(p, lo, hi, (both.lie_lo, both.lie_hi)) == 0
    if shrink < 0.1:  # on small leaves the form is the tighter one on most rows
        assert (bound[0] > plain.lie_lo).mean() > 0.5
        assert (both.lie_lo > plain.lie_lo).mean() > 0.5  # and leaf_bounds uses it


def _control_misses(p: Problem, lo: np.ndarray, hi: np.ndarray) -> int:
    """Points whose controls, less the control form's linear part at their own ε, fall
    outside the form's remainder (float evaluation; 1e-9 slack)."""
    v_lo, v_hi = variable_boxes(p, lo, hi)
    v = af.from_box(v_lo, v_hi)
    u = lie_form._policy_controls(p, v, v_lo, v_hi).u
    rng = np.random.default_rng(11)
    misses = 0
    r = np.diagonal(v.a, axis1=1, axis2=2)  # from_box: one symbol per variable, radius r
    for _ in range(16):
        pts = v_lo + (v_hi - v_lo) * rng.random(v_lo.shape)
        eps = np.where(r > 0, (pts - v.c) / np.where(r > 0, r, 1.0), 0.0)
        true = np.clip(p.policy.points(pts), p.control_lo, p.control_hi)
        lin = u.c + np.einsum("njk,nk->nj", u.a, eps)
        rest = true - lin
        tol = 1e-9 * (1.0 + np.abs(true))
        misses += int(((rest < u.e.lo - tol) | (rest > u.e.hi + tol)).sum())
    return misses


def test_the_control_form_holds_the_controls_at_their_epsilon() -> None:
    p = _five_d()
    lo, hi = _leaves(p, 256, 0.25, seed=3)
    assert _control_misses(p, lo, hi) == 0


def test_dropping_the_policys_relaxation_gap_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    p = _five_d()
    lo, hi = _leaves(p, 256, 0.25, seed=3)
    real = lie_form._crown_form

    def mid_plane_only(*a: object) -> af.Form:
        y = real(*a)  # type: ignore[arg-type]
        z = np.zeros_like(y.c)
        return af.Form(y.c, y.a, Interval(z, z))

    monkeypatch.setattr(lie_form, "_crown_form", mid_plane_only)
    assert _control_misses(p, lo, hi) > 0


def test_unsupported_loops_fall_back_to_the_interval_bound() -> None:
    """The sample-and-hold loop: the held control is not a function of the leaf."""
    import dataclasses

    p = dataclasses.replace(_five_d(), hold_dt=0.05)
    assert not lie_form.supported(p)
    lo, hi = _leaves(_five_d(), 4, 1.0, seed=1)
    assert lie_form.lie_bounds(p, *variable_boxes(p, lo, hi)) is None


def test_the_form_only_where_it_can_matter_decides_the_same() -> None:
    """``enough = τ`` skips the leaves the interval bound already decides: same decisions."""
    from abfcert.check.condition import certifies

    p = _five_d()
    lo, hi = _leaves(p, 512, 0.125, seed=5)
    every = leaf_bounds(p, lo, hi, lie="affine")
    some = leaf_bounds(p, lo, hi, lie="affine", enough=1e-9)
    assert (certifies(p, every, 1e-9) == certifies(p, some, 1e-9)).all()
    assert certifies(p, every, 1e-9).any() and not certifies(p, every, 1e-9).all()


def test_it_decides_at_least_what_the_interval_bound_decides() -> None:
    c = kinematic_stanley((16, 16, 6))
    a = run(c, depth=2)
    b = run(c, depth=2, lie_bound="affine")
    pa, pb = a.predicate, b.predicate
    assert pb.settings.lie_bound == "affine" and pa.settings.lie_bound == "interval"
    assert pb.counts.certified >= pa.counts.certified
    assert pb.counts.violation == pa.counts.violation


def test_an_affine_certificate_rechecks(tmp_path: Path) -> None:
    cand = tmp_path / "c.json"
    cand.write_bytes(to_bytes(kinematic_stanley((12, 12, 4))))
    cert = tmp_path / "c.cert.json"
    runner = CliRunner()
    args = ["check", str(cand), "-o", str(cert), "--workers", "1", "--quiet", "--depth", "1"]
    loud = [a for a in args if a != "--quiet"]  # the summary on stdout
    res = runner.invoke(cli, [*loud, "--lie-bound", "affine", "--require", "estimated rejected"])
    assert res.exit_code == 0, res.output
    assert "τ = 1e-09, Lie bound affine" in res.output  # the summary names the option
    statement = json.loads(base64.b64decode(json.loads(cert.read_bytes())["payload"]))
    assert statement["predicate"]["settings"]["lie_bound"] == "affine"
    res = runner.invoke(cli, ["verify", str(cert), "--candidate", str(cand), "--recheck"])
    assert res.exit_code == 0, res.output
    res = runner.invoke(cli, [*args, "--lie-bound", "zonotope"])
    assert res.exit_code == 2 and "zonotope" in res.output
