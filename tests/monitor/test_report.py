"""The report's monitor section from a real monitor file: Fig. 3d and the level maps, the
claim, and the refusal of a monitor built from another certificate."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from abfcert.cli.main import cli
from abfcert.errors import InputError
from abfcert.monitor.view import flagged_cells, monitor_view
from abfcert.report import report_from_envelope
from tests.monitor.conftest import Built
from tests.report.htmltext import visible_text


def test_the_section_shows_the_claim_and_the_figure(tmp_path: Path, leaky: Built) -> None:
    keys = [leaky.key.public_key()]
    view = monitor_view(leaky.monitor, leaky.certificate, keys)
    info = report_from_envelope(
        leaky.certificate, leaky.candidate, tmp_path / "r.html", trusted_keys=keys, monitor=view
    )
    assert "monitor" in info.sections and "monitor" in info.figures
    text = visible_text((tmp_path / "r.html").read_text())
    assert "Safety monitor" in text and "never touches" in text
    assert "safe for the horizon" in text and "Fig. 3d" in text


def test_without_the_candidate_the_maps_remain(tmp_path: Path, drift: Built) -> None:
    keys = [drift.key.public_key()]
    view = monitor_view(drift.monitor, drift.certificate, keys)
    info = report_from_envelope(
        drift.certificate, None, tmp_path / "r.html", trusted_keys=keys, monitor=view
    )
    assert "monitor" in info.figures
    assert "Give the candidate" in (tmp_path / "r.html").read_text()


def test_a_monitor_of_another_certificate_is_refused(drift: Built, leaky: Built) -> None:
    with pytest.raises(InputError, match="another certificate"):
        monitor_view(drift.monitor, leaky.certificate, [drift.key.public_key()])


def test_flagged_cells_are_any_sub_cell_in_1_to_n() -> None:
    levels = np.array([[0, 3, 9, 9], [9, 9, 9, 9]], dtype=np.uint8)  # N = 8, refine (1, 2)
    assert flagged_cells(levels, (1, 2), 8).tolist() == [True, False, False, False]


def test_the_cli_adds_the_section(tmp_path: Path, leaky: Built) -> None:
    from cryptography.hazmat.primitives import serialization

    pub = tmp_path / "k.pub"
    pub.write_bytes(
        leaky.key.public_key().public_bytes(
            serialization.Encoding.PEM, serialization.PublicFormat.SubjectPublicKeyInfo
        )
    )
    for name, data in (
        ("c.json", leaky.candidate),
        ("cert.json", leaky.certificate),
        ("m.json", leaky.monitor),
    ):
        (tmp_path / name).write_bytes(data)
    args = ["report", str(tmp_path / "cert.json"), "--candidate", str(tmp_path / "c.json"),
            "--pubkey", str(pub), "-o", str(tmp_path / "r.html")]  # fmt: skip
    res = CliRunner().invoke(cli, [*args, "--monitor", str(tmp_path / "m.json")])
    assert res.exit_code == 0, res.output
    assert 'id="monitor"' in (tmp_path / "r.html").read_text()
    bad = json.loads(leaky.monitor)
    bad["payload"] = bad["payload"][:-8] + "AAAAAAA="
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    res = CliRunner().invoke(
        cli, [*args[:-1], str(tmp_path / "r2.html"), "--monitor", str(tmp_path / "bad.json")]
    )
    assert res.exit_code == 2 and "Traceback" not in res.output, res.output
    assert not (tmp_path / "r2.html").exists()
