"""The side conditions' own leaf budget (``Settings.side_leaves_per_cell``).

B = 0.9 − tanh²x − tanh²y + ¼ tanh²(x + y) − ¼ tanh²(x + y): the last two units cancel in
the reals but not in interval evaluation, so proving the sign of B near its zero level needs
small boxes. The unsafe box x ≥ 1.82 lies just outside {B ≥ 0} (whose edge on the x-axis is
at atanh(√0.9) ≈ 1.8183): with 64 leaves a cell the refinement certifies every boundary cell
but separation is not proved; a side budget of its own proves it and changes nothing else.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path
from typing import Any

from builders import custom_candidate, layer, to_bytes
from cases import run
from click.testing import CliRunner

from abfcert.check.settings import Settings
from abfcert.cli.main import cli
from abfcert.schema.certificate import SettingsRecord


def _candidate() -> dict[str, Any]:
    identity = [[1.0 if i == j else 0.0 for j in range(4)] for i in range(4)]
    return custom_candidate(
        equations={"x": "-x", "y": "-y"},
        states=["x", "y"],
        barrier={
            "inputs": [{"source": "x"}, {"source": "y"}],
            "layers": [
                layer([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 1.0]], [0.0] * 4, "tanh"),
                layer(identity, [0.0] * 4, "square"),
                layer([[-1.0, -1.0, 0.25, -0.25]], [0.9], "identity"),
            ],
        },
        domain=([-3.0, -3.0], [3.0, 3.0]),
        cells=[6, 6],
        unsafe=[{"dims": ["x"], "lo": [1.82], "hi": [3.0]}],
        initial=[{"dims": ["x", "y"], "lo": [-0.5, -0.5], "hi": [0.5, 0.5]}],
    )


def test_the_side_budget_proves_separation_and_leaves_the_rest_alone() -> None:
    a = run(_candidate(), max_leaves_per_cell=64).predicate
    b = run(_candidate(), max_leaves_per_cell=64, side_leaves_per_cell=65536).predicate
    assert not a.separation.unsafe[0].proved and a.verdict.klass == "rejected"
    assert b.separation.unsafe[0].proved and b.verdict.summary.startswith("proved barrier")
    assert b.separation.unsafe[0].leaves_examined > a.separation.unsafe[0].leaves_examined
    assert a.counts == b.counts and a.refinement == b.refinement


def test_it_covers_the_enclosure_too() -> None:
    a = run(_candidate(), max_leaves_per_cell=4).predicate
    b = run(_candidate(), max_leaves_per_cell=4, side_leaves_per_cell=4096).predicate
    assert not a.enclosure.proved and b.enclosure.proved
    assert a.counts == b.counts


def test_the_default_is_the_refinement_budget() -> None:
    assert Settings(max_leaves_per_cell=77).side_budget == 77
    assert Settings(max_leaves_per_cell=77, side_leaves_per_cell=5).side_budget == 5


def test_it_is_recorded_shown_and_rechecks(tmp_path: Path) -> None:
    cand = tmp_path / "c.json"
    cand.write_bytes(to_bytes(_candidate()))
    cert = tmp_path / "c.cert.json"
    runner = CliRunner()
    args = ["check", str(cand), "-o", str(cert), "--workers", "1", "--quiet"]
    res = runner.invoke(cli, [*args, "--max-leaves-per-cell", "64"])
    assert res.exit_code == 1, res.output  # separation not proved
    res = runner.invoke(
        cli, [*args, "--max-leaves-per-cell", "64", "--side-leaves-per-cell", "65536"]
    )
    assert res.exit_code == 0, res.output
    assert "side-condition leaf budget 65,536/cell" in res.output
    statement = json.loads(base64.b64decode(json.loads(cert.read_bytes())["payload"]))
    assert statement["predicate"]["settings"]["side_leaves_per_cell"] == 65536
    res = runner.invoke(cli, ["verify", str(cert), "--candidate", str(cand), "--recheck"])
    assert res.exit_code == 0, res.output


def test_a_certificate_from_before_reads_as_the_refinement_budget() -> None:
    rec = json.loads(
        base64.b64decode(
            json.loads(Path("certificates/dynamic/interval.cert.json").read_bytes())["payload"]
        )
    )["predicate"]["settings"]
    rec.pop("side_leaves_per_cell", None)
    assert SettingsRecord.model_validate(rec).side_leaves_per_cell == 0


def test_a_cell_meeting_the_initial_box_on_a_face_is_checked_on_that_face() -> None:
    """The initial box 1 ≤ x ≤ 1.5, |y| ≤ 1.5 meets the cells of 0 ≤ x ≤ 1 on its face x = 1
    only. There B = 0.9 − tanh²1 − tanh²y is 0.11 at y = 0.5, the centre of the face of the
    cell 0 ≤ y ≤ 1, and −0.26 at y = 1: that cell fails. Until the tenth session bisection
    dropped a flat box's children as degenerate copies and counted such a cell proved once
    its first bound failed (the box's verdict stood: the cell beside it holds the face)."""
    c = _candidate()
    c["initial"] = [{"dims": ["x", "y"], "lo": [1.0, -1.5], "hi": [1.5, 1.5]}]
    sep = run(c, side_leaves_per_cell=4096).predicate.separation.initial[0]
    face_cell = 3 * 6 + 3  # x in [0, 1], y in [0, 1]
    assert not sep.proved and face_cell in sep.failing_cells
