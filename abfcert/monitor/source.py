"""The inputs of a monitor build: a signed certificate and the candidate it certifies.

Read in an order that trusts nothing unverified: the envelope's signature over its exact bytes
(:func:`abfcert.check.verify.open_certificate`), the schema, the certificate's internal
arithmetic (counts, ε, the decisions' digest — :func:`abfcert.check.verify.arithmetic`), the
candidate's SHA-256 against the one the certificate records, and only then the decisions.
A sampled-mode certificate is refused: its cell decisions are estimates, and a monitor built on
them could not prove anything. Every failure is an :class:`~abfcert.errors.InputError` (one
line; the CLI's exit code 2), a signature that does not verify included.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey

from abfcert.check.audit import arithmetic
from abfcert.check.decisions import decode_decisions
from abfcert.check.verify import open_certificate
from abfcert.errors import InputError, VerificationError
from abfcert.schema import load_candidate, sha256_hex
from abfcert.schema.candidate import Candidate
from abfcert.schema.certificate import Predicate


@dataclass(frozen=True)
class Source:
    """A verified certificate, its candidate, and the per-cell decisions (C order)."""

    envelope_sha256: str
    keyid: str
    predicate: Predicate
    candidate_bytes: bytes
    candidate: Candidate
    status: np.ndarray


def open_source(
    envelope: bytes,
    candidate: bytes,
    trusted_keys: Sequence[Ed25519PublicKey] | None = None,
) -> Source:
    """Verify and decode (see the module doc)."""
    try:
        v, pred = open_certificate(envelope, list(trusted_keys) if trusted_keys else None)
    except VerificationError as exc:
        raise InputError(f"the certificate does not verify: {exc.one_line()}") from None
    bad = [f for f in arithmetic(pred) if not f.passed]
    if bad:
        raise InputError(
            f"the certificate is inconsistent ({bad[0].name}: {bad[0].detail})",
            field="certificate",
        )
    if pred.settings.mode != "interval":
        raise InputError(
            "the monitor needs an interval-mode certificate (sampled-mode decisions are "
            "estimates, so nothing built on them is proved)",
            field="certificate",
        )
    digest = sha256_hex(candidate)
    if digest != pred.candidate.sha256:
        raise InputError(
            f"the candidate is not the certified one (sha256 {digest}, the certificate "
            f"records {pred.candidate.sha256})",
            field="candidate",
        )
    cand = load_candidate(candidate)
    g = pred.grid
    if (
        list(cand.domain.dims) != list(g.dims)
        or list(cand.grid.cells) != list(g.cells)
        or list(cand.domain.lo) != list(g.lo)
        or list(cand.domain.hi) != list(g.hi)
    ):
        raise InputError("the candidate's domain or grid differs from the certificate's")
    status = decode_decisions(pred.decisions, g.total)
    return Source(sha256_hex(envelope), v.keyid, pred, candidate, cand, status)
