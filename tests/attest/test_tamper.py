"""Any single-byte change to what was signed, or to who signed it, is caught and named."""

from __future__ import annotations

import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from hypothesis import given, settings
from hypothesis import strategies as st

from abfcert.attest import EXAMPLE_KEY_ID, PAYLOAD_TYPE, Check, key_id, sign, verify
from abfcert.errors import SignatureError, VerificationError

from .helpers import STATEMENT, assemble, envelope_fields

positions = st.integers(min_value=0, max_value=10**6)
masks = st.integers(min_value=1, max_value=255)


def _flip(data: bytes, position: int, mask: int) -> bytes:
    i = position % len(data)
    return data[:i] + bytes([data[i] ^ mask]) + data[i + 1 :]


@pytest.fixture(scope="module")
def parts(key: Ed25519PrivateKey) -> dict[str, object]:
    return envelope_fields(sign(STATEMENT, key))


@settings(deadline=None, max_examples=300)
@given(position=positions, mask=masks)
def test_flipping_a_payload_byte_fails_signature(
    key: Ed25519PrivateKey, parts: dict[str, bytes], position: int, mask: int
) -> None:
    envelope = assemble(
        _flip(parts["payload"], position, mask), PAYLOAD_TYPE, str(parts["keyid"]), parts["sig"]
    )
    with pytest.raises(SignatureError) as info:
        verify(envelope, [key.public_key()])
    assert info.value.field == Check.SIGNATURE


@settings(deadline=None, max_examples=300)
@given(position=positions, mask=masks)
def test_flipping_a_signature_byte_fails_signature(
    key: Ed25519PrivateKey, parts: dict[str, bytes], position: int, mask: int
) -> None:
    envelope = assemble(
        parts["payload"], PAYLOAD_TYPE, str(parts["keyid"]), _flip(parts["sig"], position, mask)
    )
    with pytest.raises(SignatureError) as info:
        verify(envelope, [key.public_key()])
    assert info.value.field == Check.SIGNATURE


@settings(deadline=None, max_examples=200)
@given(keyid=st.text(max_size=80) | st.text("0123456789abcdef", min_size=64, max_size=64))
def test_changing_the_keyid_fails_key_id(
    key: Ed25519PrivateKey, parts: dict[str, bytes], keyid: str
) -> None:
    if keyid == key_id(key.public_key()):
        return
    envelope = assemble(parts["payload"], PAYLOAD_TYPE, keyid, parts["sig"])
    for trusted in ([key.public_key()], None):
        with pytest.raises(VerificationError) as info:
            verify(envelope, trusted)
        expected = Check.SIGNATURE if trusted is None and keyid == EXAMPLE_KEY_ID else Check.KEY_ID
        assert info.value.field == expected


@settings(deadline=None, max_examples=200)
@given(position=st.integers(min_value=0, max_value=63), digit=st.sampled_from("0123456789abcdef"))
def test_one_hex_digit_of_the_keyid_fails_key_id(
    key: Ed25519PrivateKey, parts: dict[str, bytes], position: int, digit: str
) -> None:
    original = str(parts["keyid"])
    keyid = original[:position] + digit + original[position + 1 :]
    if keyid == original:
        return
    envelope = assemble(parts["payload"], PAYLOAD_TYPE, keyid, parts["sig"])
    with pytest.raises(VerificationError) as info:
        verify(envelope, [key.public_key()])
    assert info.value.field == Check.KEY_ID


@settings(deadline=None, max_examples=200)
@given(payload_type=st.text(max_size=60))
def test_changing_the_payload_type_fails_payload_type(
    key: Ed25519PrivateKey, parts: dict[str, bytes], payload_type: str
) -> None:
    if payload_type == PAYLOAD_TYPE:
        return
    envelope = assemble(parts["payload"], payload_type, str(parts["keyid"]), parts["sig"])
    with pytest.raises(VerificationError) as info:
        verify(envelope, [key.public_key()])
    assert info.value.field == Check.PAYLOAD_TYPE
