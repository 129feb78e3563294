"""DSSE v1 (Dead Simple Signing Envelope): pre-authentication encoding and the envelope.

The signature never covers the payload alone but its pre-authentication encoding

    PAE(type, body) = "DSSEv1" SP LEN(type) SP type SP LEN(body) SP body

with ``LEN`` the byte length as ASCII decimal and ``type`` in UTF-8, so neither the payload
type nor the boundary between type and body can be changed without breaking it.

The envelope abfcert writes and reads is the DSSE JSON form restricted to what abfcert signs:

    {"payload": base64(body), "payloadType": type, "signatures": [{"keyid": id, "sig": base64(s)}]}

with standard, padded base64 in its one canonical spelling (other spellings of the same bytes
are refused, so an envelope cannot be re-spelled unnoticed), exactly one signature, and no
other fields. It is written as RFC 8785 canonical JSON. Malformed envelopes raise
:class:`InputError`; whether the signature holds is for :mod:`abfcert.attest.verifier`.
"""

from __future__ import annotations

import base64
import binascii

from pydantic import BaseModel, ConfigDict, ValidationError, field_validator

from abfcert.attest.canonical import canonicalize, parse_json
from abfcert.errors import InputError

PAYLOAD_TYPE = "application/vnd.in-toto+json"
"""The only payload type abfcert signs: an in-toto Statement."""


def pae(payload_type: str, payload: bytes) -> bytes:
    """DSSE v1 pre-authentication encoding of ``payload`` under ``payload_type``."""
    try:
        kind = payload_type.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise InputError("payload type is not valid Unicode text") from exc
    return b"DSSEv1 %d %b %d %b" % (len(kind), kind, len(payload), payload)


def b64encode(data: bytes) -> str:
    """Standard base64 with padding (RFC 4648 §4)."""
    return base64.b64encode(data).decode("ascii")


def b64decode(text: str) -> bytes:
    """Decode standard padded base64; ``ValueError`` for another alphabet or spelling."""
    try:
        data = base64.b64decode(text.encode("ascii"), validate=True)
    except (UnicodeEncodeError, binascii.Error) as exc:
        raise ValueError("not valid base64") from exc
    if b64encode(data) != text:
        raise ValueError("not canonical base64 (standard alphabet, padded)")
    return data


class _Wire(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class EnvelopeSignature(_Wire):
    """One DSSE signature: the signer's key id and the base64 Ed25519 signature."""

    keyid: str
    sig: str

    @field_validator("sig")
    @classmethod
    def _base64(cls, value: str) -> str:
        b64decode(value)
        return value

    def sig_bytes(self) -> bytes:
        """The decoded signature."""
        return b64decode(self.sig)


class Envelope(_Wire):
    """A DSSE envelope; field names are the wire names of the DSSE JSON form."""

    payload: str
    payloadType: str  # camelCase: the DSSE wire name
    signatures: list[EnvelopeSignature]

    @field_validator("payload")
    @classmethod
    def _base64(cls, value: str) -> str:
        b64decode(value)
        return value

    @field_validator("signatures")
    @classmethod
    def _one(cls, value: list[EnvelopeSignature]) -> list[EnvelopeSignature]:
        if len(value) != 1:
            raise ValueError(f"exactly one signature is expected, found {len(value)}")
        return value

    def payload_bytes(self) -> bytes:
        """The exact decoded payload bytes, the ones the signature covers."""
        return b64decode(self.payload)


def encode_envelope(payload_type: str, payload: bytes, keyid: str, sig: bytes) -> bytes:
    """The canonical JSON bytes of the envelope carrying ``payload`` and one signature."""
    envelope = Envelope(
        payload=b64encode(payload),
        payloadType=payload_type,
        signatures=[EnvelopeSignature(keyid=keyid, sig=b64encode(sig))],
    )
    return canonicalize(envelope.model_dump())


def parse_envelope(data: bytes) -> Envelope:
    """Parse UTF-8 JSON envelope bytes into an :class:`Envelope` (:class:`InputError` if not)."""
    try:
        raw, repeated = parse_json(data)
    except InputError as exc:
        raise InputError(f"envelope is {exc.message}") from exc
    if repeated:
        raise InputError(f"envelope: duplicate key {repeated[0]!r}")
    if not isinstance(raw, dict):
        raise InputError(f"envelope must be a JSON object, not {type(raw).__name__}")
    if "payload" not in raw and {"system", "barrier"} <= raw.keys():
        raise InputError(
            "this is a candidate, not a certificate (give the candidate with --candidate)"
        )
    try:
        return Envelope.model_validate(raw)
    except ValidationError as exc:
        raise InputError(f"envelope: {_describe(exc)}") from exc


def _describe(exc: ValidationError) -> str:
    error = exc.errors()[0]
    where = ".".join(str(part) for part in error["loc"]) or "envelope"
    message = str(error["msg"]).removeprefix("Value error, ")
    return f"{where}: {message}"
