"""sign → verify round trips, and every check failing for the right reason, in order."""

from __future__ import annotations

import dataclasses
import math

import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from abfcert.attest import (
    EXAMPLE_KEY_ID,
    PAYLOAD_TYPE,
    Check,
    canonicalize,
    key_id,
    load_example_public_key,
    load_private_key,
    sign,
    verify,
)
from abfcert.errors import InputError, SignatureError, VerificationError

from .helpers import STATEMENT, assemble, envelope_fields, sign_raw


def _fails(check: Check, envelope: bytes, trusted: list[object] | None = None) -> str:
    with pytest.raises(VerificationError) as info:
        verify(envelope, trusted)  # type: ignore[arg-type]
    assert info.value.field == check, info.value.one_line()
    assert info.value.one_line().startswith(f"{check}: ")
    return info.value.one_line()


@pytest.fixture(scope="module")
def example_key() -> Ed25519PrivateKey:
    from abfcert.attest.keys import _PACKAGE

    return load_private_key(_PACKAGE.parent / "certificates" / "keys" / "example-ed25519.key")


def test_round_trip(key: Ed25519PrivateKey) -> None:
    envelope = sign(STATEMENT, key)
    result = verify(envelope, [key.public_key()])
    assert result.statement == STATEMENT
    assert result.payload == canonicalize(STATEMENT)
    assert result.keyid == key_id(key.public_key())
    assert result.key_trusted
    assert not result.is_example_key
    assert envelope_fields(envelope)["payloadType"] == PAYLOAD_TYPE


def test_envelope_is_canonical_and_signing_deterministic(key: Ed25519PrivateKey) -> None:
    import json

    envelope = sign(STATEMENT, key)
    assert canonicalize(json.loads(envelope)) == envelope
    assert sign(dict(reversed(list(STATEMENT.items()))), key) == envelope


def test_verified_is_frozen(key: Ed25519PrivateKey) -> None:
    result = verify(sign(STATEMENT, key), [key.public_key()])
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.keyid = "x"  # type: ignore[misc]


def test_trusted_key_found_among_several(
    key: Ed25519PrivateKey, other_key: Ed25519PrivateKey
) -> None:
    result = verify(sign(STATEMENT, key), [other_key.public_key(), key.public_key()])
    assert result.key_trusted


def test_example_key_without_trusted_keys_is_untrusted(example_key: Ed25519PrivateKey) -> None:
    result = verify(sign(STATEMENT, example_key))
    assert result.keyid == EXAMPLE_KEY_ID
    assert result.is_example_key
    assert not result.key_trusted


def test_example_key_given_as_trusted_is_trusted(example_key: Ed25519PrivateKey) -> None:
    result = verify(sign(STATEMENT, example_key), [load_example_public_key()])
    assert result.is_example_key
    assert result.key_trusted


def test_unknown_key_without_trusted_keys_fails_key_id(key: Ed25519PrivateKey) -> None:
    _fails(Check.KEY_ID, sign(STATEMENT, key))


def test_another_key_fails_key_id(key: Ed25519PrivateKey, other_key: Ed25519PrivateKey) -> None:
    _fails(Check.KEY_ID, sign(STATEMENT, key), [other_key.public_key()])


def test_empty_trusted_list_trusts_nothing(example_key: Ed25519PrivateKey) -> None:
    _fails(Check.KEY_ID, sign(STATEMENT, example_key), [])


def test_signature_by_another_key_under_a_trusted_id_fails_signature(
    key: Ed25519PrivateKey, other_key: Ed25519PrivateKey
) -> None:
    parts = envelope_fields(sign(STATEMENT, other_key))
    forged = assemble(parts["payload"], PAYLOAD_TYPE, key_id(key.public_key()), parts["sig"])
    with pytest.raises(SignatureError):
        verify(forged, [key.public_key()])
    _fails(Check.SIGNATURE, forged, [key.public_key()])


@pytest.mark.parametrize("length", [0, 32, 63, 65])
def test_wrong_length_signature_fails_signature(key: Ed25519PrivateKey, length: int) -> None:
    parts = envelope_fields(sign(STATEMENT, key))
    bad = assemble(
        parts["payload"], PAYLOAD_TYPE, parts["keyid"], parts["sig"][:length].ljust(length, b"\0")
    )
    _fails(Check.SIGNATURE, bad, [key.public_key()])


def test_wrong_payload_type_fails_even_if_signed(key: Ed25519PrivateKey) -> None:
    envelope = sign_raw(canonicalize(STATEMENT), key, payload_type="application/json")
    message = _fails(Check.PAYLOAD_TYPE, envelope, [key.public_key()])
    assert "application/json" in message


def test_payload_type_is_covered_by_the_signature(key: Ed25519PrivateKey) -> None:
    parts = envelope_fields(sign_raw(canonicalize(STATEMENT), key, payload_type="text/plain"))
    relabelled = assemble(parts["payload"], PAYLOAD_TYPE, parts["keyid"], parts["sig"])
    _fails(Check.SIGNATURE, relabelled, [key.public_key()])


CANONICAL = canonicalize(STATEMENT)
NON_CANONICAL = {
    "whitespace": CANONICAL.replace(b",", b", "),
    "trailing newline": CANONICAL + b"\n",
    "key order": CANONICAL.replace(b'{"_type":"https://in-toto.io/Statement/v1",', b"{").replace(
        b"}]}", b'}],"_type":"https://in-toto.io/Statement/v1"}'
    ),
    "1.0 for 1": CANONICAL.replace(b'"cells":[1,', b'"cells":[1.0,'),
    "escaped letter": CANONICAL.replace(b"proved", b"\\u0070roved"),
    "duplicate key": CANONICAL.replace(b'"predicate":{', b'"predicate":{"cells":0,'),
    "huge number": CANONICAL.replace(b'"cells":[1,', b'"cells":[1e999,'),
    "huge integer": CANONICAL.replace(b'"cells":[1,', b'"cells":[9007199254740993,'),
}


@pytest.mark.parametrize("payload", list(NON_CANONICAL.values()), ids=list(NON_CANONICAL))
def test_non_canonical_payload_signed_correctly_fails_canonical(
    key: Ed25519PrivateKey, payload: bytes
) -> None:
    assert payload != CANONICAL
    message = _fails(Check.CANONICAL_FORM, sign_raw(payload, key), [key.public_key()])
    assert "payload is not canonical JSON" in message


NOT_STATEMENTS = {
    "not json": b"hello",
    "not utf-8": b'{"_type":"\xff"}',
    "NaN token": CANONICAL.replace(b'"cells":[1,', b'"cells":[NaN,'),
    "array": b"[]",
    "null": b"null",
    "no _type": canonicalize({k: v for k, v in STATEMENT.items() if k != "_type"}),
    "old _type": canonicalize({**STATEMENT, "_type": "https://in-toto.io/Statement/v0.1"}),
    "no subject": canonicalize({**STATEMENT, "subject": []}),
    "subject without digest": canonicalize({**STATEMENT, "subject": [{"name": "x"}]}),
    "digest not strings": canonicalize({**STATEMENT, "subject": [{"digest": {"sha256": 1}}]}),
    "no predicateType": canonicalize({k: v for k, v in STATEMENT.items() if k != "predicateType"}),
    "predicate not object": canonicalize({**STATEMENT, "predicate": [1]}),
}


@pytest.mark.parametrize("payload", list(NOT_STATEMENTS.values()), ids=list(NOT_STATEMENTS))
def test_signed_non_statement_fails_statement_type(key: Ed25519PrivateKey, payload: bytes) -> None:
    _fails(Check.STATEMENT_TYPE, sign_raw(payload, key), [key.public_key()])


def test_unknown_statement_fields_are_allowed(key: Ed25519PrivateKey) -> None:
    statement = {**STATEMENT, "future": {"x": 1}}
    assert verify(sign(statement, key), [key.public_key()]).statement == statement


def test_statement_checked_before_canonical_form(key: Ed25519PrivateKey) -> None:
    payload = b'{"_type": "nope"}'
    _fails(Check.STATEMENT_TYPE, sign_raw(payload, key), [key.public_key()])


def test_bytes_are_authenticated_before_they_are_read(
    key: Ed25519PrivateKey, other_key: Ed25519PrivateKey, monkeypatch: pytest.MonkeyPatch
) -> None:
    import abfcert.attest.verifier as verifier

    def never(payload: bytes) -> object:
        raise AssertionError("payload parsed before its signature was checked")

    parts = envelope_fields(sign_raw(b"not json at all", other_key))
    forged = assemble(parts["payload"], PAYLOAD_TYPE, key_id(key.public_key()), parts["sig"])
    monkeypatch.setattr(verifier, "parse_json", never)
    _fails(Check.SIGNATURE, forged, [key.public_key()])


def test_large_integral_floats_survive_sign_and_verify(key: Ed25519PrivateKey) -> None:
    statement = {**STATEMENT, "predicate": {"bounds": [2.0**53, -1e20, 1.5e300, 5e-324]}}
    result = verify(sign(statement, key), [key.public_key()])
    assert result.statement["predicate"]["bounds"] == [2.0**53, -1e20, 1.5e300, 5e-324]


def test_payload_type_checked_before_key_id(key: Ed25519PrivateKey) -> None:
    _fails(Check.PAYLOAD_TYPE, sign_raw(CANONICAL, key, payload_type="x"))


@pytest.mark.parametrize(
    "statement",
    [
        {k: v for k, v in STATEMENT.items() if k != "_type"},
        {**STATEMENT, "subject": "x"},
        {**STATEMENT, "predicate": {"epsilon": math.nan}},
        {**STATEMENT, "predicate": {"epsilon": {1, 2}}},
        [STATEMENT],
    ],
)
def test_sign_refuses_what_verify_would_refuse(key: Ed25519PrivateKey, statement: object) -> None:
    with pytest.raises(InputError):
        sign(statement, key)  # type: ignore[arg-type]


def test_sign_refuses_a_non_ed25519_key() -> None:
    from cryptography.hazmat.primitives.asymmetric import ec

    with pytest.raises(InputError, match="Ed25519"):
        sign(STATEMENT, ec.generate_private_key(ec.SECP256R1()))  # type: ignore[arg-type]


def test_malformed_envelope_is_input_error_not_verification_error() -> None:
    with pytest.raises(InputError):
        verify(b"{not json")


def test_repeated_key_is_named_in_the_canonical_failure(key: Ed25519PrivateKey) -> None:
    payload = NON_CANONICAL["duplicate key"]
    message = _fails(Check.CANONICAL_FORM, sign_raw(payload, key), [key.public_key()])
    assert "duplicate key 'cells'" in message
