"""Reports rendered once per session from real certificates (the tests only read them)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from abfcert import attest
from abfcert.report import ReportInfo, render_report, report_from_envelope
from abfcert.schema import load_candidate
from tests.report import cases
from tests.report.cases import HOSTILE


@dataclass(frozen=True)
class Rendered:
    html: str
    info: ReportInfo
    statement: dict[str, Any]
    candidate: bytes


def _read(info: ReportInfo, statement: dict[str, Any], candidate: bytes) -> Rendered:
    return Rendered(info.path.read_text(encoding="utf-8"), info, statement, candidate)


@pytest.fixture(scope="session")
def out_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("reports")


@pytest.fixture(scope="session")
def example_key() -> Any:
    return attest.load_private_key(cases.EXAMPLE_KEY)


@pytest.fixture(scope="session")
def example(out_dir: Path, example_key: Any) -> Rendered:
    """The shipped-style example: signed with the example key, rendered with its candidate."""
    statement, data = cases.check(cases.leaking_2d())
    envelope = attest.sign(statement, example_key)
    (out_dir / "example.cert.json").write_bytes(envelope)
    info = report_from_envelope(envelope, data, out_dir / "example.html")
    return _read(info, statement, data)


@pytest.fixture(scope="session")
def example_bare(out_dir: Path, example: Rendered) -> Rendered:
    """The same certificate without candidate or signature."""
    info = render_report(
        example.statement, candidate=None, signature=None, out_path=out_dir / "bare.html"
    )
    return _read(info, example.statement, example.candidate)


@pytest.fixture(scope="session")
def sphere(out_dir: Path) -> Rendered:
    statement, data = cases.check(cases.sphere_3d())
    info = render_report(
        statement, candidate=load_candidate(data), signature=None, out_path=out_dir / "sphere.html"
    )
    return _read(info, statement, data)


@pytest.fixture(scope="session")
def conditional(out_dir: Path) -> Rendered:
    statement, data = cases.check(cases.hidden_2d())
    info = render_report(
        statement, candidate=None, signature=None, out_path=out_dir / "conditional.html"
    )
    return _read(info, statement, data)


@pytest.fixture(scope="session")
def sampled(out_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Rendered:
    statement, data = cases.check_sampled_mode(
        cases.leaking_2d(30), tmp_path_factory.mktemp("sampled")
    )
    info = render_report(
        statement, candidate=load_candidate(data), signature=None, out_path=out_dir / "sampled.html"
    )
    return _read(info, statement, data)


@pytest.fixture(scope="session")
def hostile(out_dir: Path) -> Rendered:
    """Every free-text field a candidate controls carries markup (and mathtext for figures)."""
    trajectory = {
        "controller": f"neural {HOSTILE} $\\frac{{1}}{{0}}$",
        "dims": ["x", "y"],
        "points": [[0.1, 0.1], [0.3, 0.2], [0.5, 0.1]],
    }
    cand = cases.leaking_2d(
        24,
        description=HOSTILE,
        samples={"trajectories": [trajectory, {**trajectory, "controller": "stanley"}]},
    )
    cand["name"] = f"{HOSTILE}\"'&"
    cand["system"]["units"] = {"x": "$\\sqrt{", "y": "<b>m</b>"}
    statement, data = cases.check(cand)
    info = render_report(
        statement, candidate=load_candidate(data), signature=None, out_path=out_dir / "hostile.html"
    )
    return _read(info, statement, data)


@pytest.fixture(scope="session")
def all_reports(
    example: Rendered,
    example_bare: Rendered,
    sphere: Rendered,
    conditional: Rendered,
    sampled: Rendered,
    hostile: Rendered,
) -> dict[str, Rendered]:
    return {
        "example": example,
        "bare": example_bare,
        "sphere": sphere,
        "conditional": conditional,
        "sampled": sampled,
        "hostile": hostile,
    }
