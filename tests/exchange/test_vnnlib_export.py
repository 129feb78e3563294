"""``abfcert export vnnlib``: a verified certificate's open cells as a VNN-COMP benchmark whose
boxes contain the cells (outward decimals) and whose graph is the checker's L_f B."""

from __future__ import annotations

import base64
import csv
import json
import math
import re
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from builders import to_bytes
from click.testing import CliRunner

from abfcert import api, attest
from abfcert.check.grid import Grid
from abfcert.check.problem import compile_candidate
from abfcert.check.run import decode_decisions
from abfcert.check.witness import lie_points
from abfcert.cli.main import cli
from abfcert.exchange.lie_graph import point_inputs
from abfcert.exchange.vnnlib import decimal
from abfcert.schema import load_candidate

from .candidates import KINEMATIC, mlp_loop
from .graphs import run

ASSERT = re.compile(r"^\(assert \((<=|>=) ([XY])_(\d+) (-?[0-9.]+)\)\)$")


def _key() -> Any:
    return attest.load_private_key(attest.example_private_key_path())


def _certified(tmp: Path, c: dict[str, Any], name: str = "c") -> tuple[Path, Path, Any]:
    data = to_bytes(c)
    cert = api.check(data, key=_key(), workers=1, depth=0)
    cand_path, cert_path = tmp / f"{name}.json", tmp / f"{name}.cert.json"
    cand_path.write_bytes(data)
    assert cert.envelope is not None
    cert_path.write_bytes(cert.envelope)
    return cand_path, cert_path, cert.predicate


@pytest.fixture(scope="module")
def loop(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Any]:
    return _certified(tmp_path_factory.mktemp("loop"), mlp_loop(16))


def _export(cert: Path, cand: Path, out: Path, *extra: str) -> Any:
    args = ["export", "vnnlib", str(cert), "--candidate", str(cand), "-o", str(out), *extra]
    return CliRunner().invoke(cli, args)


def _parse(text: str) -> tuple[dict[int, list[str]], list[tuple[str, int, str]]]:
    """Input bounds [lo, hi] per X_i, and the output constraints (op, j, number)."""
    xs: dict[int, list[str]] = {}
    ys = []
    for line in text.splitlines():
        m = ASSERT.match(line)
        if not m:
            assert line == "" or line.startswith(("(declare-const", ";")), line
            continue
        op, kind, i, num = m.groups()
        if kind == "X":
            xs.setdefault(int(i), ["", ""])[0 if op == ">=" else 1] = num
        else:
            ys.append((op, int(i), num))
    return xs, ys


def _outward(text: str, x: float, direction: str) -> bool:
    """The decimal lies beyond x (or on it), and by at most one float64 step."""
    q, f = Fraction(text), float(text)
    if direction == "down":
        return q <= Fraction(x) and f in (x, math.nextafter(x, -math.inf))
    return q >= Fraction(x) and f in (x, math.nextafter(x, math.inf))


def test_undecided_cells_become_a_benchmark(tmp_path: Path, loop: tuple[Path, Path, Any]) -> None:
    cand, cert, pred = loop
    out = tmp_path / "bench"
    res = _export(cert, cand, out)
    assert res.exit_code == 0, res.output
    rows = list(csv.reader((out / "instances.csv").read_text().splitlines()))
    assert 0 < len(rows) == pred.counts.undecided
    manifest = json.loads((out / "manifest.json").read_text())
    c = load_candidate(cand.read_bytes())
    grid = Grid.build(c.domain.lo, c.domain.hi, c.grid.cells)
    codes = decode_decisions(pred.decisions, pred.grid.total)
    tau = pred.settings.tau
    p = compile_candidate(c)
    for (onnx_path, vnnlib_path, timeout), cell in zip(rows, manifest["cells"], strict=True):
        assert (onnx_path, vnnlib_path, timeout) == ("onnx/lie.onnx", cell["vnnlib"], "60")
        assert (
            codes[cell["cell"]] == pred.decisions.codes["undecided"]
            and cell["status"] == "undecided"
        )
        lo, hi = grid.boxes(np.array([cell["cell"]]))
        xs, ys = _parse((out / vnnlib_path).read_text())
        assert sorted(xs) == [0, 1, 2]  # x, y, then the disturbance w
        for i in range(2):
            assert _outward(xs[i][0], lo[0, i], "down") and _outward(xs[i][1], hi[0, i], "up")
        assert _outward(xs[2][0], -0.1, "down") and _outward(xs[2][1], 0.1, "up")
        assert ys[:2] == [(">=", 1, "0"), ("<=", 1, "0")]
        assert ys[2][:2] == ("<=", 0) and _outward(ys[2][2], tau, "up")
        # the graph at the cell's centre, w at an end of W, is the checker's L_f B
        centre = 0.5 * (lo + hi)
        fixed = np.array([[0.0, 0.0, 0.1]])
        y = run((out / "onnx" / "lie.onnx").read_bytes(), point_inputs(p, centre, fixed))
        np.testing.assert_allclose(y[0, 0], lie_points(p, centre, fixed)[0], rtol=1e-9, atol=1e-9)
    assert [v["name"] for v in manifest["inputs"]] == ["x", "y", "w"]


@pytest.mark.parametrize(
    ("which", "statuses"),
    [("uncertified", {"undecided", "violation"}), ("all", {"certified", "undecided", "violation"})],
)
def test_cell_kinds(
    tmp_path: Path, loop: tuple[Path, Path, Any], which: str, statuses: set[str]
) -> None:
    cand, cert, pred = loop
    res = _export(cert, cand, tmp_path / "b", "--cells", which, "--timeout", "7.5")
    assert res.exit_code == 0, res.output
    cells = json.loads((tmp_path / "b" / "manifest.json").read_text())["cells"]
    assert {c["status"] for c in cells} == statuses
    k = pred.counts
    expected = k.undecided + k.violation + (k.certified if which == "all" else 0)
    assert len(cells) == expected
    assert (tmp_path / "b" / "instances.csv").read_text().splitlines()[0].endswith(",7.5")


def test_whole_cell_property_and_relu_saturation(
    tmp_path: Path, loop: tuple[Path, Path, Any]
) -> None:
    cand, cert, _ = loop
    res = _export(cert, cand, tmp_path / "b", "--no-zero-crossing", "--saturation", "relu")
    assert res.exit_code == 0, res.output
    first = sorted((tmp_path / "b" / "vnnlib").iterdir())[0]
    _, ys = _parse(first.read_text())
    assert [y[:2] for y in ys] == [("<=", 0)]
    import onnx

    ops = {n.op_type for n in onnx.load(str(tmp_path / "b" / "onnx" / "lie.onnx")).graph.node}
    assert "Relu" in ops and "Min" not in ops


def test_gamma_condition_asks_for_b_nonnegative(tmp_path: Path) -> None:
    c = mlp_loop(8)
    c["condition"] = {"kind": "gamma", "gamma": 0.25}
    cand, cert, _ = _certified(tmp_path, c)
    res = _export(cert, cand, tmp_path / "b", "--cells", "all", "--first", "2")
    assert res.exit_code == 0, res.output
    first = sorted((tmp_path / "b" / "vnnlib").iterdir())[0]
    _, ys = _parse(first.read_text())
    assert [y[:2] for y in ys] == [(">=", 1), ("<=", 0)]


def test_shipped_kinematic_certificate(tmp_path: Path) -> None:
    """Its certificate leaves no cell undecided; --cells all still exports boundary cells."""
    cand, cert = KINEMATIC / "candidate.json", KINEMATIC / "certificate.json"
    res = _export(cert, cand, tmp_path / "none")
    assert res.exit_code == 0, res.output
    assert "nothing is left" in res.output
    assert (tmp_path / "none" / "instances.csv").read_text() == ""
    res = _export(cert, cand, tmp_path / "some", "--cells", "all", "--first", "4")
    assert res.exit_code == 0, res.output
    assert "4 of" in res.output
    assert len((tmp_path / "some" / "instances.csv").read_text().splitlines()) == 4


def _refused(res: Any, out: Path, needle: str) -> None:
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], res.output


def test_tampered_certificate_is_refused(tmp_path: Path, loop: tuple[Path, Path, Any]) -> None:
    cand, cert, _ = loop
    env = json.loads(cert.read_text())
    payload = base64.b64decode(env["payload"]).replace(b'"undecided":', b'"undecidex":', 1)
    env["payload"] = base64.b64encode(payload).decode()
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(env))
    _refused(_export(bad, cand, tmp_path / "b"), tmp_path / "b", "does not verify")
    assert not (tmp_path / "b").exists()


def test_other_candidate_is_refused(tmp_path: Path, loop: tuple[Path, Path, Any]) -> None:
    _, cert, _ = loop
    _refused(
        _export(cert, KINEMATIC / "candidate.json", tmp_path / "b"),
        tmp_path / "b",
        "candidate hash",
    )
    assert not (tmp_path / "b").exists()


def test_non_empty_target_is_refused(tmp_path: Path, loop: tuple[Path, Path, Any]) -> None:
    cand, cert, _ = loop
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "keep.txt").write_text("mine")
    _refused(_export(cert, cand, tmp_path / "b"), tmp_path / "b", "not an empty directory")
    assert [p.name for p in (tmp_path / "b").iterdir()] == ["keep.txt"]


def test_zero_order_hold_is_refused(tmp_path: Path) -> None:
    c = mlp_loop(8)
    c["loop"] = {"kind": "zero_order_hold", "dt": 0.01}
    cand, cert, _ = _certified(tmp_path, c)
    _refused(_export(cert, cand, tmp_path / "b"), tmp_path / "b", "zero-order-hold")
    assert not (tmp_path / "b").exists()


def test_outward_decimals() -> None:
    rng = np.random.default_rng(5)
    xs = [0.1, -0.1, 1e-9, 30.0, -0.0, 5e-324, -1.7976931348623157e308, 2.0**-1022, 1 / 3]
    xs += list(rng.normal(size=300) * 10.0 ** rng.integers(-30, 30, 300))
    for x in xs:
        down, up = decimal(x, "down"), decimal(x, "up")
        assert "e" not in down and "e" not in up  # plain decimals, as SMT-LIB writes them
        assert _outward(down, x, "down") and _outward(up, x, "up"), x
