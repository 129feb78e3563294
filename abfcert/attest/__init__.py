"""Signed certificates: canonical JSON, in-toto statements, DSSE envelopes, Ed25519 keys.

A certificate is an in-toto Statement v1, serialised as RFC 8785 canonical JSON, signed with
Ed25519 over the DSSE pre-authentication encoding, inside a DSSE envelope. :func:`sign` makes
one; :func:`verify` checks the exact received bytes before reading them. Failed checks raise
:class:`~abfcert.errors.VerificationError` (a bad signature
:class:`~abfcert.errors.SignatureError`), malformed input :class:`~abfcert.errors.InputError`.
"""

from __future__ import annotations

from abfcert.attest.canonical import canonicalize
from abfcert.attest.dsse import PAYLOAD_TYPE, Envelope, pae, parse_envelope
from abfcert.attest.files import write_atomic
from abfcert.attest.keys import (
    EXAMPLE_KEY_ID,
    default_key_dir,
    example_private_key_path,
    example_public_key_path,
    generate_keypair,
    is_example_key,
    key_id,
    load_example_public_key,
    load_private_key,
    load_public_key,
)
from abfcert.attest.signer import sign
from abfcert.attest.statement import STATEMENT_TYPE, make_statement
from abfcert.attest.verifier import Check, Verified, verify

__all__ = [
    "EXAMPLE_KEY_ID",
    "PAYLOAD_TYPE",
    "STATEMENT_TYPE",
    "Check",
    "Envelope",
    "Verified",
    "canonicalize",
    "default_key_dir",
    "example_private_key_path",
    "example_public_key_path",
    "generate_keypair",
    "is_example_key",
    "key_id",
    "load_example_public_key",
    "load_private_key",
    "load_public_key",
    "make_statement",
    "pae",
    "parse_envelope",
    "sign",
    "verify",
    "write_atomic",
]
