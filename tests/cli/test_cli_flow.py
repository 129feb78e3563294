"""End-to-end CLI runs on small grids: check → verify → show, tampering, another payload."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import pytest
from builders import to_bytes
from cases import leaking_arc, stable
from click.testing import CliRunner

from abfcert import attest
from abfcert.cli.main import cli


@pytest.fixture
def certified(tmp_path: Path, runner: CliRunner) -> tuple[Path, Path]:
    cand = tmp_path / "cand.json"
    cand.write_bytes(to_bytes(leaking_arc(2.0, 24)))
    cert = tmp_path / "cert.json"
    res = runner.invoke(cli, ["check", str(cand), "-o", str(cert), "--workers", "1", "--quiet"])
    assert res.exit_code == 1, res.output  # it leaks: rejected, the requirement is not met
    assert cert.is_file()
    return cand, cert


def test_check_exit_codes_and_summary(tmp_path: Path, runner: CliRunner) -> None:
    cand = tmp_path / "s.json"
    cand.write_bytes(to_bytes(stable()))
    res = runner.invoke(
        cli, ["check", str(cand), "-o", str(tmp_path / "c.json"), "--workers", "1", "--quiet"]
    )
    assert res.exit_code == 0, res.output
    assert "proved barrier" in res.output and "ε_cells" in res.output and "claim:" in res.output
    res = runner.invoke(
        cli,
        [
            "check",
            str(cand),
            "-o",
            str(tmp_path / "c2.json"),
            "--workers",
            "1",
            "--quiet",
            "--require",
            "proved barrier",
            "--epsilon-max",
            "0.5",
        ],
    )
    assert res.exit_code == 0 and "from --epsilon-max" in res.output


def test_verify_and_show(certified: tuple[Path, Path], runner: CliRunner) -> None:
    cand, cert = certified
    res = runner.invoke(cli, ["verify", str(cert), "--candidate", str(cand), "--recheck"])
    assert res.exit_code == 0, res.output
    assert "valid" in res.output and "EXAMPLE key" in res.output
    res = runner.invoke(cli, ["show", str(cert)])
    assert res.exit_code == 0 and "rejected" in res.output


def _tamper_envelope(
    cert: Path,
    *,
    payload_byte: int | None = None,
    sig_byte: int | None = None,
    keyid: str | None = None,
) -> bytes:
    env = json.loads(cert.read_bytes())
    if payload_byte is not None:
        raw = bytearray(base64.b64decode(env["payload"]))
        raw[payload_byte % len(raw)] ^= 0x01
        env["payload"] = base64.b64encode(bytes(raw)).decode()
    if sig_byte is not None:
        raw = bytearray(base64.b64decode(env["signatures"][0]["sig"]))
        raw[sig_byte % len(raw)] ^= 0x80
        env["signatures"][0]["sig"] = base64.b64encode(bytes(raw)).decode()
    if keyid is not None:
        env["signatures"][0]["keyid"] = keyid
    return json.dumps(env).encode()


@pytest.mark.parametrize("where", [0, 17, 1000, -1])
def test_tampered_payload_fails(
    certified: tuple[Path, Path], runner: CliRunner, tmp_path: Path, where: int
) -> None:
    _, cert = certified
    bad = tmp_path / "bad.json"
    bad.write_bytes(_tamper_envelope(cert, payload_byte=where))
    res = runner.invoke(cli, ["verify", str(bad)])
    assert res.exit_code == 1 and "signature" in res.output


def test_tampered_signature_and_keyid_fail(
    certified: tuple[Path, Path], runner: CliRunner, tmp_path: Path
) -> None:
    _, cert = certified
    bad = tmp_path / "bad.json"
    bad.write_bytes(_tamper_envelope(cert, sig_byte=5))
    res = runner.invoke(cli, ["verify", str(bad)])
    assert res.exit_code == 1 and "signature" in res.output
    bad.write_bytes(_tamper_envelope(cert, keyid="0" * 64))
    res = runner.invoke(cli, ["verify", str(bad)])
    assert res.exit_code == 1 and "key" in res.output


def test_another_candidate_fails_the_hash(
    certified: tuple[Path, Path], runner: CliRunner, tmp_path: Path
) -> None:
    _, cert = certified
    other = tmp_path / "other.json"
    other.write_bytes(to_bytes(stable()))
    res = runner.invoke(cli, ["verify", str(cert), "--candidate", str(other)])
    assert res.exit_code == 1 and "candidate hash" in res.output


def test_signed_payload_of_another_type_is_refused(runner: CliRunner, tmp_path: Path) -> None:
    key = attest.load_private_key(attest.example_private_key_path())
    st = attest.make_statement("x", "a" * 64, "https://example.com/other/v1", {"hello": 1})
    p = tmp_path / "other.json"
    p.write_bytes(attest.sign(st, key))
    res = runner.invoke(cli, ["verify", str(p)])
    assert res.exit_code == 1 and "predicateType" in res.output
    st2 = attest.make_statement(
        "x",
        "a" * 64,
        "https://abfcert.dev/certificate/v1",
        {"schema_version": "abfcert/certificate/v0"},
    )
    p.write_bytes(attest.sign(st2, key))
    res = runner.invoke(cli, ["verify", str(p)])
    assert res.exit_code == 2 and "schema_version" in res.output


def test_keygen_writes_a_0600_private_key(runner: CliRunner, tmp_path: Path) -> None:
    res = runner.invoke(cli, ["keygen", "--out", str(tmp_path / "k")])
    assert res.exit_code == 0
    assert (tmp_path / "k" / "abfcert-ed25519.key").stat().st_mode & 0o777 == 0o600


def test_python_api_check_and_verify(tmp_path: Path) -> None:
    import abfcert
    from abfcert.check.settings import Settings

    key = attest.load_private_key(attest.example_private_key_path())
    data = to_bytes(stable())
    cert = abfcert.check(data, settings=Settings(workers=1), key=key, output=tmp_path / "c.json")
    assert cert.predicate.verdict.klass == "barrier" and cert.envelope is not None
    rep = abfcert.verify(tmp_path / "c.json", candidate=data, recheck=True)
    assert rep.ok and rep.example_key
