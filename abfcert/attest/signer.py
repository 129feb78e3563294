"""Signing: statement → canonical payload → Ed25519 over PAE → DSSE envelope bytes."""

from __future__ import annotations

from collections.abc import Mapping

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from abfcert.attest.canonical import canonicalize
from abfcert.attest.dsse import PAYLOAD_TYPE, encode_envelope, pae
from abfcert.attest.keys import key_id
from abfcert.attest.statement import statement_problem
from abfcert.errors import InputError


def sign(statement: Mapping[str, object], private_key: Ed25519PrivateKey) -> bytes:
    """The canonical DSSE envelope bytes carrying ``statement``, signed by ``private_key``.

    payload = JCS(statement); sig = Ed25519(private_key, PAE(PAYLOAD_TYPE, payload)).
    A statement that :func:`~abfcert.attest.verify` would refuse is refused here
    (:class:`InputError`), so nothing unverifiable is ever signed.
    """
    if not isinstance(private_key, Ed25519PrivateKey):
        raise InputError("signing needs an Ed25519 private key")
    problem = statement_problem(statement)
    if problem is not None:
        raise InputError(f"refusing to sign: not an in-toto Statement v1: {problem}")
    payload = canonicalize(statement)
    signature = private_key.sign(pae(PAYLOAD_TYPE, payload))
    return encode_envelope(PAYLOAD_TYPE, payload, key_id(private_key.public_key()), signature)
