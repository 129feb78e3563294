"""The per-cell decisions as recorded in a certificate, and the digests a re-check compares.

Decisions: one status byte per base cell (C order), zlib-compressed, base64, with the sha256 of
the raw bytes. Digests: of the decisions, of the boundary cells with their zero probes and
decisions, and of the boundary cells' B and Lie bounds (compared bit for bit only on a matching
environment)."""

from __future__ import annotations

import base64
import hashlib
import zlib

import numpy as np

from abfcert.check.status import STATUS_NAMES
from abfcert.schema import certificate as cm


def encode_decisions(status: np.ndarray) -> cm.Decisions:
    raw = status.astype(np.uint8).tobytes()
    return cm.Decisions(
        codes={n: i for i, n in enumerate(STATUS_NAMES)},
        data=base64.b64encode(zlib.compress(raw, 9)).decode("ascii"),
        sha256=hashlib.sha256(raw).hexdigest(),
    )


def decode_decisions(d: cm.Decisions, total: int) -> np.ndarray:
    """The per-cell status codes of a certificate (C order)."""
    raw = zlib.decompress(base64.b64decode(d.data, validate=True), bufsize=total)
    return np.frombuffer(raw, dtype=np.uint8)


def digest(*arrays: np.ndarray) -> str:
    """sha256 over the arrays' bytes, in order."""
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()
