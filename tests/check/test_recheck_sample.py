"""``verify --recheck-sample N``: a seeded sample of boundary cells re-decided alone must match
the certificate, a wrong recorded decision among them must be caught, and misuse is one line
with exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from abfcert.attest import parse_envelope
from abfcert.check.decisions import decode_decisions, encode_decisions
from abfcert.check.recheck_sample import recheck_sample, sample_cells
from abfcert.check.status import CERTIFIED, UNDECIDED
from abfcert.cli.main import cli
from abfcert.schema import certificate as cm

DYN = Path(__file__).resolve().parents[2] / "certificates" / "dynamic"


def _predicate(cert: Path) -> cm.Predicate:
    raw = json.loads(parse_envelope(cert.read_bytes()).payload_bytes())["predicate"]
    return cm.Predicate.model_validate(raw)


def test_a_sample_re_decides_as_recorded_with_its_witnesses() -> None:
    pred = _predicate(DYN / "interval.cert.json")
    found = recheck_sample(pred, (DYN / "candidate.json").read_bytes(), 60, seed=1)
    assert [f.name for f in found] == ["recheck sample: witnesses", "recheck sample: decisions"]
    assert all(f.passed for f in found), found
    assert "60 of 60" in found[-1].detail


def test_a_wrong_recorded_decision_in_the_sample_is_caught() -> None:
    pred = _predicate(DYN / "interval.cert.json")
    status = decode_decisions(pred.decisions, 22_500).copy()
    # the first seed whose sample holds an undecided cell (the shipped certificate has few)
    seed = next(k for k in range(1000) if (status[sample_cells(status, 40, k)] == UNDECIDED).any())
    cells = sample_cells(status, 40, seed)
    victim = next(int(c) for c in cells if status[c] == UNDECIDED)
    status[victim] = CERTIFIED  # an undecided cell recorded as certified
    forged = pred.model_copy(update={"decisions": encode_decisions(status)})
    found = recheck_sample(forged, (DYN / "candidate.json").read_bytes(), 40, seed=seed)
    bad = [f for f in found if not f.passed]
    assert [f.name for f in bad] == ["recheck sample: decisions"]
    assert f"first differing cell {victim}" in bad[0].detail


def test_the_sample_is_seeded_and_drawn_from_boundary_cells_only() -> None:
    status = np.zeros(1000, dtype=np.uint8)
    status[100:200] = CERTIFIED
    status[500:520] = UNDECIDED
    a, b = sample_cells(status, 50, 7), sample_cells(status, 50, 7)
    assert np.array_equal(a, b) and a.size == 50 and np.all(np.diff(a) > 0)
    assert np.all(((a >= 100) & (a < 200)) | ((a >= 500) & (a < 520)))
    assert sample_cells(status, 10_000, 0).size == 120


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--recheck-sample", "5"], "--recheck-sample needs --candidate"),
        (["--recheck", "--recheck-sample", "5", "--candidate", "C"], "choose one"),
        (["--recheck-sample", "5", "--candidate", "C", "--sampled"], "sampled-mode"),
    ],
)
def test_misuse_is_one_line_and_exit_2(args: list[str], message: str) -> None:
    cert = DYN / ("sampled.cert.json" if "--sampled" in args else "interval.cert.json")
    args = [str(DYN / "candidate.json") if a == "C" else a for a in args if a != "--sampled"]
    res = CliRunner().invoke(cli, ["verify", str(cert), *args])
    assert res.exit_code == 2, res.output
    assert message in res.output
    assert "Traceback" not in res.output


def test_a_recorded_budget_beyond_the_settings_is_refused() -> None:
    pred = _predicate(DYN / "interval.cert.json")
    assert pred.refinement is not None
    big = pred.settings.max_leaves_per_cell + 1
    forged = pred.model_copy(
        update={"refinement": pred.refinement.model_copy(update={"leaf_budget_per_cell": big})}
    )
    (found,) = recheck_sample(forged, (DYN / "candidate.json").read_bytes(), 10)
    assert not found.passed and "budget" in found.detail
