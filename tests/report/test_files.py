"""Reports from signed files: verification first, the candidate only if it is the certified one."""

from __future__ import annotations

import base64
import json

import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from abfcert import attest
from abfcert.errors import InputError, SignatureError, VerificationError
from abfcert.report import regenerate, report_from_envelope, report_from_files
from abfcert.report.__main__ import main
from abfcert.report.files import shipped_certificates, shipped_layout
from tests.report.cases import REPO
from tests.report.htmltext import visible_text


def test_example_key_report_says_so(example):
    text = visible_text(example.html)
    assert "deliberately public example key" in text
    assert "valid Ed25519 signature" in text
    assert "its sha256 matches the certificate" in text


def test_tampered_envelope_writes_nothing(out_dir, example):
    env = json.loads((out_dir / "example.cert.json").read_bytes())
    payload = base64.b64decode(env["payload"]).replace(b'"klass":"rejected"', b'"klass":"barrier"')
    env["payload"] = base64.b64encode(payload).decode()
    target = out_dir / "tampered.html"
    with pytest.raises(SignatureError):
        report_from_envelope(json.dumps(env).encode(), None, target)
    assert not target.exists()


def test_unknown_key_is_rendered_as_not_verified_or_refused(out_dir, example):
    other = Ed25519PrivateKey.generate()
    envelope = attest.sign(example.statement, other)
    info = report_from_envelope(envelope, None, out_dir / "unknown.html")
    html = info.path.read_text()
    assert "data-unverified" in html and "NOT VERIFIED" in html
    with pytest.raises(VerificationError):
        report_from_envelope(envelope, None, out_dir / "refused.html", allow_unknown_key=False)
    trusted = report_from_envelope(
        envelope, None, out_dir / "trusted.html", trusted_keys=[other.public_key()]
    )
    assert "data-unverified" not in trusted.path.read_text()
    assert "(trusted)" in visible_text(trusted.path.read_text())


def test_a_different_candidate_is_refused(out_dir, example):
    envelope = (out_dir / "example.cert.json").read_bytes()
    with pytest.raises(InputError, match="not the certified one"):
        report_from_envelope(envelope, example.candidate + b" ", out_dir / "wrong.html")


def test_regenerate_and_the_module_command(tmp_path, out_dir, example, capsys):
    cert = (out_dir / "example.cert.json").read_bytes()
    folder = tmp_path / "certificates" / "toy"
    folder.mkdir(parents=True)
    (folder / "certificate.json").write_bytes(cert)
    (folder / "candidate.json").write_bytes(example.candidate)
    other = tmp_path / "certificates" / "plain"
    other.mkdir()
    (other / "plain.cert.json").write_bytes(cert)
    infos = regenerate(tmp_path / "certificates")
    assert [(i.path.parent.name, i.path.name) for i in infos] == [
        ("plain", "plain.report.html"),
        ("toy", "report.html"),
    ]
    assert (
        "barrier" not in infos[0].figures and "barrier" in infos[1].figures
    )  # only with the candidate
    assert main(["regenerate", str(other)]) == 0
    assert "plain.report.html: proved rejected" in capsys.readouterr().out
    (folder / "certificate.json").write_bytes(b"{}")
    assert main(["render", str(folder / "certificate.json"), "-o", str(tmp_path / "x.html")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and not (tmp_path / "x.html").exists()


SHIPPED = shipped_certificates(REPO / "certificates")


@pytest.mark.skipif(not SHIPPED, reason="no certificates are shipped under certificates/ yet")
@pytest.mark.parametrize("cert", SHIPPED, ids=[p.relative_to(REPO).as_posix() for p in SHIPPED])
def test_every_shipped_certificate_has_a_current_report(cert, tmp_path):
    candidate, report = shipped_layout(cert)
    assert report.is_file(), (
        f"run: python -m abfcert.report regenerate certificates ({report} missing)"
    )
    fresh = report_from_files(cert, tmp_path / "fresh.html", candidate=candidate)
    assert fresh.evidence in report.read_text(encoding="utf-8")
