"""The monitor file: signed like certificates, tied to its certificate, and hostile variants are
refused with one-line errors before anything in them is used."""

from __future__ import annotations

import base64
import hashlib
import json
import zlib
from collections.abc import Callable
from typing import Any

import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from abfcert import attest
from abfcert.errors import AbfcertError, InputError, SignatureError, VerificationError
from abfcert.monitor import Monitor
from abfcert.schema import monitor as mm
from abfcert.schema import sha256_hex
from tests.monitor.conftest import Built


def _statement(built: Built) -> dict[str, Any]:
    return attest.verify(built.monitor, [built.key.public_key()]).statement


def _resigned(built: Built, edit: Callable[[dict[str, Any]], None]) -> bytes:
    st = json.loads(json.dumps(_statement(built)))
    edit(st["predicate"])
    return attest.sign(st, built.key)


def _open(built: Built, data: bytes) -> Monitor:
    return Monitor.from_bytes(data, [built.key.public_key()])


def test_round_trip_and_what_the_file_records(drift: Built) -> None:
    mon = drift.open()
    p = mon.predicate
    assert p.certificate.sha256 == sha256_hex(drift.certificate)
    assert p.certificate.candidate_sha256 == sha256_hex(drift.candidate)
    assert _statement(drift)["subject"][0]["digest"]["sha256"] == sha256_hex(drift.certificate)
    assert p.horizon.steps == 20 and p.horizon.dt == 0.05
    assert p.assumptions.disturbances[0].name == "w"
    assert p.assumptions.loop == "sample_and_hold"
    assert "never touches" in p.claim
    assert sum(p.counts.per_level) == p.grid.monitor_total == mon.levels.size
    assert mon.key_trusted and not mon.example_key


def test_a_tampered_byte_is_refused(drift: Built) -> None:
    env = json.loads(drift.monitor)
    payload = bytearray(base64.b64decode(env["payload"]))
    payload[len(payload) // 2] ^= 1
    env["payload"] = base64.b64encode(bytes(payload)).decode()
    with pytest.raises(SignatureError):
        _open(drift, json.dumps(env).encode())


def test_an_unknown_key_is_refused(drift: Built) -> None:
    with pytest.raises(VerificationError, match="key"):
        Monitor.from_bytes(drift.monitor)  # only the example key is known
    with pytest.raises(VerificationError, match="key"):
        Monitor.from_bytes(drift.monitor, [Ed25519PrivateKey.generate().public_key()])


def test_a_certificate_is_not_a_monitor(drift: Built) -> None:
    with pytest.raises(InputError, match="is this a monitor file"):
        _open(drift, drift.certificate)


def _set_levels(raw: bytes, *, sha: str | None = None) -> Callable[[dict[str, Any]], None]:
    def edit(p: dict[str, Any]) -> None:
        p["levels"]["data"] = base64.b64encode(zlib.compress(raw)).decode()
        p["levels"]["sha256"] = sha or hashlib.sha256(raw).hexdigest()

    return edit


def test_levels_whose_digest_differs_are_refused(drift: Built) -> None:
    raw = bytes(drift.open().levels.ravel())
    with pytest.raises(VerificationError, match="sha256"):
        _open(drift, _resigned(drift, _set_levels(raw, sha="0" * 64)))


def test_a_decompression_bomb_is_refused(drift: Built) -> None:
    total = drift.open().levels.size
    with pytest.raises(InputError, match="more than the grid"):
        _open(drift, _resigned(drift, _set_levels(bytes(50 * total))))


def test_short_levels_and_levels_beyond_n_are_refused(drift: Built) -> None:
    total = drift.open().levels.size
    with pytest.raises(InputError, match="levels hold"):
        _open(drift, _resigned(drift, _set_levels(bytes(total - 1))))
    with pytest.raises(InputError, match="exceeds"):
        _open(drift, _resigned(drift, _set_levels(bytes([200]) * total)))


def test_counts_that_do_not_match_the_levels_are_refused(drift: Built) -> None:
    def edit(p: dict[str, Any]) -> None:
        p["counts"]["per_level"][0] += 1

    with pytest.raises(InputError, match="counts"):
        _open(drift, _resigned(drift, edit))


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("monitor_cells", [1, 1], "monitor_cells"),
        ("refine", [0, 1], "refine"),
        ("edges_sha256", "0" * 64, "edges"),
        ("total", 7, "total"),
    ],
)
def test_wrong_grid_dimensions_are_refused(
    drift: Built, field: str, value: object, message: str
) -> None:
    def edit(p: dict[str, Any]) -> None:
        p["grid"][field] = value

    with pytest.raises(InputError, match=message):
        _open(drift, _resigned(drift, edit))


def test_another_schema_version_is_refused(drift: Built) -> None:
    def edit(p: dict[str, Any]) -> None:
        p["schema_version"] = "abfcert/monitor/v0"

    with pytest.raises(InputError, match="schema_version"):
        _open(drift, _resigned(drift, edit))


def test_a_subject_that_is_not_the_certificate_is_refused(drift: Built) -> None:
    st = json.loads(json.dumps(_statement(drift)))
    st["subject"][0]["digest"]["sha256"] = "1" * 64
    with pytest.raises(VerificationError, match="subject"):
        _open(drift, attest.sign(st, drift.key))


@pytest.mark.parametrize("junk", [b"", b"{", b"[]", b'{"payload": 1}', b"\xff\xfe"])
def test_junk_is_one_line_bad_input(drift: Built, junk: bytes) -> None:
    with pytest.raises(AbfcertError) as e:
        _open(drift, junk)
    assert "\n" not in e.value.one_line()


def test_the_schema_file_names_the_monitor_statement() -> None:
    assert mm.MonitorStatement.model_json_schema(by_alias=True)["title"] == "MonitorStatement"
