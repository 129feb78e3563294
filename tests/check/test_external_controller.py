"""External controllers (an MPC, a closed stack): declared, never evaluated. Only the sampled
mode accepts them; a driver supplies the actions; the estimate equals that of the same law
written analytically; everything that would evaluate or bound them refuses in one line."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from builders import custom_candidate, quadratic_barrier, to_bytes
from click.testing import CliRunner

from abfcert.check.bounds import gradient_bounds, leaf_bounds
from abfcert.check.grid import Grid
from abfcert.check.problem import compile_candidate
from abfcert.check.run import check_candidate
from abfcert.check.sampled import check_sampled, emit_queries
from abfcert.check.settings import Settings
from abfcert.cli.main import cli
from abfcert.drivers.equations import answer
from abfcert.errors import InputError
from abfcert.schema import load_candidate

SAMPLED = {
    "kind": "sampled",
    "sampled": {"dt": 0.01, "jacobian_step": 0.001, "accel_bound": 2.0, "second_order_bound": 0.5},
}
EXTERNAL = {
    "kind": "external",
    "name": "law",
    "description": "u = −x, run by the test's driver",
    "reads": ["x", "y"],
    "controls": ["u"],
    "parameters": {"gain": 1.0},
}


def _loop(controller: dict[str, Any]) -> dict[str, Any]:
    """ẋ = −x + u, ẏ = −y with B = 1 − x² − y²; the law u = −x makes L_f B = 4x² + 2y² > 0."""
    return custom_candidate(
        equations={"x": "-x + u", "y": "-y"},
        states=["x", "y"],
        controller=controller,
        barrier=quadratic_barrier(["x", "y"]),
        domain=([-2.0, -2.0], [2.0, 2.0]),
        cells=[40, 40],
        unsafe=[{"dims": ["x"], "lo": [1.5], "hi": [2.0]}],
        initial=[{"dims": ["x", "y"], "lo": [-0.2, -0.2], "hi": [0.2, 0.2]}],
        mode=SAMPLED,
    )


def _law(x: np.ndarray, w: np.ndarray) -> np.ndarray:
    return -x[:, :1]


def _estimate(cand: bytes, tmp: Path, control: Any = None) -> Any:
    q = tmp / "q.json"
    emit_queries(cand, q)
    ts = answer(cand, q.read_bytes(), control=control, source="test law" if control else None)
    return check_sampled(cand, ts.model_dump_json().encode(), Settings(workers=1))


def test_the_estimate_equals_the_analytic_law_s(tmp_path: Path) -> None:
    analytic = to_bytes(_loop({"kind": "analytic", "laws": {"u": "-x"}}))
    external = to_bytes(_loop(EXTERNAL))
    a = _estimate(analytic, tmp_path)
    e = _estimate(external, tmp_path, _law)
    pa, pe = a.predicate, e.predicate
    assert pe.verdict.evidence == "estimated"
    assert pe.counts == pa.counts and pe.epsilon == pa.epsilon
    assert pa.counts.certified > 0
    assert any("external controller law" in s for s in pe.claim.assumptions)
    assert "external controller law" in pe.claim.text
    assert not any("external" in s for s in pa.claim.assumptions)


def test_the_interval_mode_refuses_it() -> None:
    data = to_bytes(_loop(EXTERNAL))
    with pytest.raises(InputError, match="external: the interval mode cannot bound it"):
        check_candidate(data, Settings(workers=1))


def test_anything_that_evaluates_it_refuses() -> None:
    p = compile_candidate(load_candidate(to_bytes(_loop(EXTERNAL))))
    with pytest.raises(InputError, match="cannot evaluate or bound"):
        p.policy.points(np.zeros((1, 2)))
    with pytest.raises(InputError, match="cannot evaluate or bound"):
        p.policy.bounds(np.zeros((1, 2)), np.ones((1, 2)))


def test_the_equations_driver_needs_its_actions(tmp_path: Path) -> None:
    cand = to_bytes(_loop(EXTERNAL))
    q = tmp_path / "q.json"
    emit_queries(cand, q)
    with pytest.raises(InputError, match="external: the equations driver cannot run it"):
        answer(cand, q.read_bytes())


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"mode": {"kind": "interval", "sampled": SAMPLED["sampled"]}}, "only be estimated"),
        ({"controller": {**EXTERNAL, "reads": ["x", "z"]}}, "reads"),
        ({"controller": {**EXTERNAL, "controls": ["v"]}}, "controls"),
        ({"controller": {**EXTERNAL, "name": ""}}, "name"),
    ],
    ids=["interval-mode", "unknown-read", "wrong-controls", "no-name"],
)
def test_malformed_external_controllers_are_refused(change: dict[str, Any], message: str) -> None:
    c = _loop(EXTERNAL)
    c.update(change)
    with pytest.raises(InputError, match=message):
        load_candidate(to_bytes(c))


def test_the_cli_checks_it_in_its_declared_mode(tmp_path: Path) -> None:
    """No --mode: the candidate's own (sampled) mode, which needs transitions; --mode interval
    is refused in one line, and no certificate is written."""
    path = tmp_path / "external.json"
    path.write_bytes(to_bytes(_loop(EXTERNAL)))
    out = tmp_path / "cert.json"
    runner = CliRunner()
    r = runner.invoke(cli, ["check", str(path), "-o", str(out), "--quiet"])
    assert r.exit_code == 2 and "needs --transitions" in r.output and not out.exists()
    assert "Traceback" not in r.output
    r = runner.invoke(cli, ["check", str(path), "--mode", "interval", "-o", str(out), "--quiet"])
    assert r.exit_code == 2 and "interval mode cannot bound it" in r.output and not out.exists()
    q = tmp_path / "q.json"
    r = runner.invoke(cli, ["check", str(path), "--emit-queries", str(q)])
    assert r.exit_code == 0 and json.loads(q.read_text())["points"]
    r = runner.invoke(
        cli, ["drive", str(q), "--candidate", str(path), "-o", str(tmp_path / "t.json")]
    )
    assert r.exit_code == 2 and "has no abfcert driver" in r.output and "Traceback" not in r.output


def test_gradient_bounds_are_leaf_bounds_gradients() -> None:
    """The sampled mode's ∇B bounds are bit-identical to those leaf_bounds computes (the
    shipped sampled certificates recheck unchanged)."""
    cand = load_candidate(to_bytes(_loop({"kind": "analytic", "laws": {"u": "-x"}})))
    p = compile_candidate(cand)
    grid = Grid.build(cand.domain.lo, cand.domain.hi, [37, 41])
    lo, hi = grid.boxes(np.arange(0, grid.n_cells, 3))
    g_lo, g_hi = gradient_bounds(p, lo, hi)
    lb = leaf_bounds(p, lo, hi)
    assert g_lo.tobytes() == lb.g_lo.tobytes() and g_hi.tobytes() == lb.g_hi.tobytes()


@pytest.mark.parametrize("sampled", [False, True])
def test_the_unchecked_model_assumption_names_what_the_mode_reads(sampled: bool) -> None:
    """A model that was not cross-checked: the interval mode rests on its equations, the
    sampled mode on the transitions (it never reads the equations) — the claim says which."""
    from abfcert.check.claim import claim_sentence

    _, _, assumptions, _ = claim_sentence(
        disturbances=[], hidden=[], hidden_proved=None, tau=1e-9, loop="continuous",
        condition="boundary", gamma=None, sampled=sampled, certified=1, cross_checked=None,
    )  # fmt: skip
    text = " ".join(assumptions)
    assert ("transitions are the vehicle's own" in text) == sampled
    assert ("equations model the vehicle" in text) != sampled
