"""Shared builders for the attest tests: envelopes assembled by hand, around the API."""

from __future__ import annotations

import base64
import json
from typing import Any

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from abfcert.attest import PAYLOAD_TYPE, STATEMENT_TYPE, canonicalize, key_id, pae

STATEMENT: dict[str, Any] = {
    "_type": STATEMENT_TYPE,
    "subject": [{"name": "candidate.json", "digest": {"sha256": "ab" * 32}}],
    "predicateType": "https://abfcert.example/certificate/v1",
    "predicate": {"epsilon": 0.0123, "cells": [1, 2, 3], "verdict": "proved almost-barrier"},
}


def b64(data: bytes) -> str:
    return base64.b64encode(data).decode("ascii")


def envelope_fields(envelope: bytes) -> dict[str, Any]:
    """The envelope as a dict, with payload and sig decoded to bytes."""
    raw = json.loads(envelope)
    return {
        "payload": base64.b64decode(raw["payload"]),
        "payloadType": raw["payloadType"],
        "keyid": raw["signatures"][0]["keyid"],
        "sig": base64.b64decode(raw["signatures"][0]["sig"]),
    }


def assemble(payload: bytes, payload_type: str, keyid: str, sig: bytes) -> bytes:
    """Envelope bytes from parts, with no checks: the tests decide what is wrong."""
    return canonicalize(
        {
            "payload": b64(payload),
            "payloadType": payload_type,
            "signatures": [{"keyid": keyid, "sig": b64(sig)}],
        }
    )


def sign_raw(payload: bytes, key: Ed25519PrivateKey, payload_type: str = PAYLOAD_TYPE) -> bytes:
    """Correctly sign arbitrary payload bytes, bypassing ``sign``'s refusals."""
    sig = key.sign(pae(payload_type, payload))
    return assemble(payload, payload_type, key_id(key.public_key()), sig)
