"""Verification of a signed envelope, in an order that reads nothing before it is trusted.

1. parse the envelope (malformed JSON, base64 or shape: :class:`InputError`);
2. payload type: must be :data:`PAYLOAD_TYPE`;
3. key id: the signature's keyid must be the id of a trusted key; with no trusted keys
   given, only the shipped example key is tried, and the result says it is not trusted;
4. signature: Ed25519 over PAE(payloadType, payload) of the exact decoded payload bytes
   (:class:`SignatureError`);
5. statement type: only now is the payload parsed as JSON; it must be an in-toto
   Statement v1;
6. canonical form: the payload bytes must equal the RFC 8785 form of what they parse to,
   so that exactly one byte string stands for a given statement.

Every failure after parsing is a :class:`VerificationError` whose ``field`` is the
:class:`Check` that failed; its message starts with that name.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey

from abfcert.attest.canonical import canonicalize, parse_json
from abfcert.attest.dsse import PAYLOAD_TYPE, pae, parse_envelope
from abfcert.attest.keys import EXAMPLE_KEY_ID, is_example_key, key_id, load_example_public_key
from abfcert.attest.statement import statement_problem
from abfcert.errors import InputError, SignatureError, VerificationError

_ED25519_SIGNATURE_BYTES = 64


class Check(StrEnum):
    """The verification checks, in the order they run."""

    PAYLOAD_TYPE = "payload type"
    KEY_ID = "key id"
    SIGNATURE = "signature"
    STATEMENT_TYPE = "statement type"
    CANONICAL_FORM = "canonical form"


@dataclass(frozen=True)
class Verified:
    """A verified envelope: the signed bytes, the statement they hold, and who signed them.

    ``key_trusted`` is true only when the signing key was among the caller's trusted keys;
    ``is_example_key`` flags the deliberately public example key (integrity, not authority).
    """

    payload: bytes
    statement: dict[str, Any]
    keyid: str
    key_trusted: bool
    is_example_key: bool


def verify(
    envelope_bytes: bytes, trusted_keys: Sequence[Ed25519PublicKey] | None = None
) -> Verified:
    """Verify a DSSE envelope holding a signed in-toto Statement v1 (see the module doc)."""
    envelope = parse_envelope(envelope_bytes)
    if envelope.payloadType != PAYLOAD_TYPE:
        raise VerificationError(
            f"is {_show(envelope.payloadType)}, expected {PAYLOAD_TYPE!r}",
            field=Check.PAYLOAD_TYPE,
        )
    signature = envelope.signatures[0]
    key, trusted = _select_key(signature.keyid, trusted_keys)
    payload = envelope.payload_bytes()
    _check_signature(key, signature.sig_bytes(), pae(envelope.payloadType, payload))
    statement, duplicates = _read_statement(payload)
    _check_canonical(payload, statement, duplicates)
    return Verified(
        payload=payload,
        statement=statement,
        keyid=signature.keyid,
        key_trusted=trusted,
        is_example_key=is_example_key(signature.keyid),
    )


def _select_key(
    keyid: str, trusted_keys: Sequence[Ed25519PublicKey] | None
) -> tuple[Ed25519PublicKey, bool]:
    """The public key named by ``keyid`` and whether the caller trusts it."""
    if trusted_keys is None:
        if keyid != EXAMPLE_KEY_ID:
            raise VerificationError(
                f"signed by key {_show(keyid)}, which is not the example key; "
                "give its public key to verify it",
                field=Check.KEY_ID,
            )
        return load_example_public_key(), False
    for key in trusted_keys:
        if key_id(key) == keyid:
            return key, True
    raise VerificationError(
        f"signed by key {_show(keyid)}, which is none of the {len(trusted_keys)} trusted keys",
        field=Check.KEY_ID,
    )


def _check_signature(key: Ed25519PublicKey, sig: bytes, message: bytes) -> None:
    if len(sig) != _ED25519_SIGNATURE_BYTES:
        raise SignatureError(
            f"is {len(sig)} bytes; an Ed25519 signature is {_ED25519_SIGNATURE_BYTES}",
            field=Check.SIGNATURE,
        )
    try:
        key.verify(sig, message)
    except InvalidSignature as exc:
        raise SignatureError(
            "does not verify over the payload bytes with the named key", field=Check.SIGNATURE
        ) from exc


def _read_statement(payload: bytes) -> tuple[dict[str, Any], list[str]]:
    """Parse the (already authenticated) payload; also return any repeated object keys."""
    try:
        parsed, repeated = parse_json(payload)
    except InputError as exc:
        raise VerificationError(f"payload is {exc.message}", field=Check.STATEMENT_TYPE) from exc
    problem = statement_problem(parsed)
    if problem is not None or not isinstance(parsed, dict):
        raise VerificationError(
            f"payload is not an in-toto Statement v1: {problem or 'not an object'}",
            field=Check.STATEMENT_TYPE,
        )
    return parsed, repeated


def _check_canonical(payload: bytes, statement: dict[str, Any], duplicates: list[str]) -> None:
    if duplicates:
        raise VerificationError(
            f"payload is not canonical JSON (duplicate key {_show(duplicates[0])})",
            field=Check.CANONICAL_FORM,
        )
    try:
        canonical = canonicalize(statement)
    except InputError as exc:
        raise VerificationError(
            f"payload is not canonical JSON ({exc.message})", field=Check.CANONICAL_FORM
        ) from exc
    if canonical != payload:
        raise VerificationError("payload is not canonical JSON", field=Check.CANONICAL_FORM)


def _show(value: str) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."
