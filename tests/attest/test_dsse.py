"""DSSE pre-authentication encoding and the envelope parser."""

from __future__ import annotations

import base64
import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from abfcert.attest import PAYLOAD_TYPE, canonicalize, pae, parse_envelope
from abfcert.attest.dsse import encode_envelope
from abfcert.errors import InputError


def test_pae_matches_the_dsse_spec_example() -> None:
    assert (
        pae("http://example.com/HelloWorld", b"hello world")
        == b"DSSEv1 29 http://example.com/HelloWorld 11 hello world"
    )


def test_pae_counts_utf8_bytes() -> None:
    assert pae("é", b"") == b"DSSEv1 2 \xc3\xa9 0 "


def _unpae(message: bytes) -> tuple[str, bytes]:
    """Inverse of PAE, written independently of it."""
    magic, rest = message.split(b" ", 1)
    assert magic == b"DSSEv1"
    n, rest = rest.split(b" ", 1)
    kind, rest = rest[: int(n)], rest[int(n) :]
    assert rest[:1] == b" "
    m, body = rest[1:].split(b" ", 1)
    assert len(body) == int(m)
    return kind.decode("utf-8"), body


@settings(deadline=None)
@given(st.text(), st.binary())
def test_pae_is_uniquely_decodable(kind: str, body: bytes) -> None:
    if any(0xD800 <= ord(c) <= 0xDFFF for c in kind):
        with pytest.raises(InputError):
            pae(kind, body)
        return
    assert _unpae(pae(kind, body)) == (kind, body)


def _good() -> dict[str, object]:
    return {
        "payload": base64.b64encode(b"{}").decode(),
        "payloadType": PAYLOAD_TYPE,
        "signatures": [{"keyid": "k", "sig": base64.b64encode(bytes(64)).decode()}],
    }


def _with(**changes: object) -> bytes:
    raw = _good()
    raw.update(changes)
    return json.dumps(raw).encode()


def test_parses_a_well_formed_envelope() -> None:
    envelope = parse_envelope(_with())
    assert envelope.payload_bytes() == b"{}"
    assert envelope.signatures[0].sig_bytes() == bytes(64)


def test_encode_is_canonical_and_round_trips() -> None:
    data = encode_envelope(PAYLOAD_TYPE, b"payload", "id", b"s" * 64)
    assert canonicalize(json.loads(data)) == data
    envelope = parse_envelope(data)
    assert envelope.payload_bytes() == b"payload"
    assert envelope.payloadType == PAYLOAD_TYPE
    assert envelope.signatures[0].keyid == "id"


SIG = {"keyid": "k", "sig": base64.b64encode(bytes(64)).decode()}
MALFORMED = {
    "not utf-8": b"\xff\xfe{}",
    "utf-16": json.dumps(_good()).encode("utf-16"),
    "not json": b"{",
    "empty": b"",
    "array": b"[]",
    "string": b'"x"',
    "NaN constant": b'{"payload": NaN}',
    "duplicate key": b'{"payload": "e30=", "payload": "e30=", "payloadType": "x"}',
    "missing payload": json.dumps({"payloadType": "x", "signatures": [SIG]}).encode(),
    "extra field": _with(extra=1),
    "payload not a string": _with(payload=123),
    "payloadType not a string": _with(payloadType=None),
    "signatures not a list": _with(signatures=SIG),
    "no signatures": _with(signatures=[]),
    "two signatures": _with(signatures=[SIG, SIG]),
    "signature extra field": _with(signatures=[{**SIG, "cert": "x"}]),
    "keyid missing": _with(signatures=[{"sig": SIG["sig"]}]),
    "keyid not a string": _with(signatures=[{"keyid": 7, "sig": SIG["sig"]}]),
    "payload bad base64": _with(payload="not base64!"),
    "payload unpadded": _with(payload="e30"),
    "payload url-safe alphabet": _with(payload=base64.urlsafe_b64encode(b"\xfb\xff").decode()),
    "payload non-canonical bits": _with(payload="aGl="),
    "payload with newline": _with(payload="e3\n0="),
    "payload non-ascii": _with(payload="é30="),
    "sig bad base64": _with(signatures=[{"keyid": "k", "sig": "%%%"}]),
    "sig non-canonical": _with(signatures=[{"keyid": "k", "sig": "AB=="}]),
    "deep nesting": b"[" * 100_000 + b"]" * 100_000,
}


@pytest.mark.parametrize("data", list(MALFORMED.values()), ids=list(MALFORMED))
def test_malformed_envelopes_are_input_errors(data: bytes) -> None:
    with pytest.raises(InputError) as info:
        parse_envelope(data)
    assert "\n" not in info.value.one_line()


def test_signature_count_message_is_clear() -> None:
    with pytest.raises(InputError, match="exactly one signature is expected, found 2"):
        parse_envelope(_with(signatures=[SIG, SIG]))
