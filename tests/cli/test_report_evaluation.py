"""``abfcert report --evaluation``: end to end from a real ``abfcert evaluate`` run on the shipped
kinematic candidate, an old-format file, and the refusals (another candidate, hostile files,
the output over an input): exit 2 in one line, never a traceback, no report written."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from builders import stable_linear_2d, to_bytes
from click.testing import CliRunner

from abfcert.cli.main import cli
from abfcert.schema.common import Limits
from tests.report.evaluations import hand_evaluation, old_format
from tests.report.evaluations import to_bytes as ev_bytes
from tests.report.htmltext import visible_text

ROOT = Path(__file__).resolve().parents[2]
KIN = ROOT / "certificates" / "kinematic"
FIGURES = ("evaluation-escapes", "evaluation-trajectories", "evaluation-tracking")


def _refused(res, out: Path, needle: str) -> None:
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output and "internal error" not in res.output, res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), res.output
    assert needle in lines[0], lines[0]
    assert not out.exists()


@pytest.fixture(scope="module")
def kinematic_evaluation(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pytest.importorskip("torch")
    out = tmp_path_factory.mktemp("kin") / "evaluation.json"
    res = CliRunner().invoke(
        cli,
        [
            "evaluate", str(KIN / "candidate.json"), "--controllers", "neural,stanley",
            "-n", "6", "--seconds", "0.2", "--track-seconds", "0.5", "-o", str(out), "--quiet",
        ],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    return out


@pytest.mark.learn
def test_report_with_a_real_evaluation(kinematic_evaluation: Path, tmp_path: Path) -> None:
    ev = json.loads(kinematic_evaluation.read_text())
    for c in ev["controllers"]:
        assert 0 < len(c["samples"]) <= Limits.MAX_EVALUATION_SAMPLES
        assert {s["kappa"] for s in c["samples"]} == {"random", "worst"}
        assert all(len(s["points"]) <= Limits.MAX_EVALUATION_POINTS for s in c["samples"])
        assert all(len(s["points"][0]) == 3 for s in c["samples"])  # (d_e, θ_e, v)
        assert len(c["trace"]["t"]) == 51  # 0.5 s at 0.01 s, both ends
    assert ev["reference"] == [0.0, 0.0, 30.0]
    out = tmp_path / "r.html"
    args = ["report", str(KIN / "certificate.json"), "--candidate", str(KIN / "candidate.json")]
    res = CliRunner().invoke(
        cli, [*args, "--evaluation", str(kinematic_evaluation), "-o", str(out)]
    )
    assert res.exit_code == 0, res.output
    html = out.read_text()
    assert 'id="evaluation"' in html and '<a href="#evaluation">' in html
    for key in FIGURES:
        assert f'id="fig-{key}"' in html
    text = visible_text(html)
    assert "Simulation, not proof" in text and "slice at v = 30 m/s" in text
    assert "stanley" in text and "worst-case κ (greedy adversary)" in text

    old = tmp_path / "old.json"
    old.write_text(json.dumps(old_format(ev)))
    out2 = tmp_path / "r-old.html"
    res = CliRunner().invoke(cli, [*args, "--evaluation", str(old), "-o", str(out2)])
    assert res.exit_code == 0, res.output
    html = out2.read_text()
    assert 'id="fig-evaluation-escapes"' in html and 'id="fig-evaluation-trajectories"' not in html
    assert "records no sample trajectories" in visible_text(html)


def test_an_evaluation_of_another_candidate_is_refused(tmp_path: Path) -> None:
    other = tmp_path / "other.json"
    other.write_bytes(
        ev_bytes(hand_evaluation(b'{"name": "c"}', ["d_e", "theta_e", "v"], drawing=False))
    )
    out = tmp_path / "r.html"
    res = CliRunner().invoke(
        cli,
        ["report", str(KIN / "certificate.json"), "--candidate", str(KIN / "candidate.json"),
         "--evaluation", str(other), "-o", str(out)],
    )  # fmt: skip
    _refused(res, out, "the evaluation is of another candidate")


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict]:  # type: ignore[type-arg]
    d = tmp_path_factory.mktemp("small")
    cand = d / "c.json"
    data = to_bytes(stable_linear_2d(12))
    cand.write_bytes(data)
    cert = d / "cert.json"
    res = CliRunner().invoke(
        cli, ["check", str(cand), "-o", str(cert), "--workers", "1", "--quiet"]
    )
    assert res.exit_code == 0, res.output
    return cand, cert, hand_evaluation(data, ["x", "y"])


def test_small_certificate_with_a_hand_built_evaluation(small, tmp_path: Path) -> None:
    cand, cert, doc = small
    ev = tmp_path / "ev.json"
    ev.write_bytes(ev_bytes(doc))
    out = tmp_path / "r.html"
    res = CliRunner().invoke(
        cli,
        ["report", str(cert), "--candidate", str(cand), "--evaluation", str(ev), "-o", str(out)],
    )
    assert res.exit_code == 0, res.output
    html = out.read_text()
    for key in FIGURES:
        assert f'id="fig-{key}"' in html


def _hostile(doc: dict) -> list[tuple[str, bytes, str]]:  # type: ignore[type-arg]
    text = ev_bytes(doc)
    big = json.loads(text)
    big["controllers"][0]["samples"] *= 6
    wrong = json.loads(text)
    wrong["schema_version"] = "abfcert/evaluation/v2"
    return [
        ("not JSON", b'{"schema_version": ', "evaluation is not valid JSON"),
        ("NaN", text.replace(b'"share": 0.0', b'"share": NaN', 1), "NaN is not allowed"),
        ("schema version", json.dumps(wrong).encode(), "evaluation.schema_version"),
        ("oversize samples", json.dumps(big).encode(), "evaluation.controllers[0].samples"),
        ("empty file", b"", "evaluation is not valid JSON"),
    ]


@pytest.mark.parametrize("which", range(5), ids=["json", "nan", "version", "oversize", "empty"])
def test_hostile_evaluation_files(small, tmp_path: Path, which: int) -> None:
    cand, cert, doc = small
    _, data, needle = _hostile(doc)[which]
    ev = tmp_path / "ev.json"
    ev.write_bytes(data)
    out = tmp_path / "r.html"
    res = CliRunner().invoke(
        cli,
        ["report", str(cert), "--candidate", str(cand), "--evaluation", str(ev), "-o", str(out)],
    )
    _refused(res, out, needle)
    assert ev.read_bytes() == data


def test_missing_evaluation_file_and_output_over_it(small, tmp_path: Path) -> None:
    _, cert, doc = small
    out = tmp_path / "r.html"
    res = CliRunner().invoke(
        cli, ["report", str(cert), "--evaluation", str(tmp_path / "nope.json"), "-o", str(out)]
    )
    _refused(res, out, "cannot read evaluation")
    ev = tmp_path / "ev.json"
    ev.write_bytes(ev_bytes(doc))
    res = CliRunner().invoke(cli, ["report", str(cert), "--evaluation", str(ev), "-o", str(ev)])
    assert res.exit_code == 2 and "would overwrite the input" in res.output, res.output
    assert ev.read_bytes() == ev_bytes(doc)
