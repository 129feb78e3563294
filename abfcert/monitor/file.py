"""Reading a monitor file: signature over the exact bytes first, then the schema, then the levels.

1. :func:`abfcert.attest.verify` (DSSE envelope, Ed25519 over the PAE of the exact payload,
   canonical JSON, in-toto Statement) — a tampered byte fails here;
2. the predicate type and schema version, then the pydantic schema;
3. the statement's subject digest equals the recorded certificate digest;
4. the levels: bounded decompression (never more than the grid's cell count), the SHA-256 of
   the raw bytes, one byte per cell of the grid, every level at most N + 1.

Failures raise :class:`~abfcert.errors.InputError` (malformed) or
:class:`~abfcert.errors.VerificationError` (a signature or digest that does not verify); both
are one line.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import zlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey

from abfcert import attest
from abfcert.errors import InputError, VerificationError
from abfcert.schema import monitor as mm
from abfcert.schema import validate


@dataclass(frozen=True)
class OpenedMonitor:
    """A verified monitor file: who signed it, its predicate and the decoded levels (flat)."""

    verified: attest.Verified
    predicate: mm.MonitorPredicate
    levels: np.ndarray


def decode_levels(lv: mm.Levels, total: int, steps: int) -> np.ndarray:
    """The per-cell levels (uint8, C order), refused unless they match the grid and digest."""
    try:
        packed = base64.b64decode(lv.data.encode("ascii"), validate=True)
        z = zlib.decompressobj()
        raw = z.decompress(packed, total + 1)
        if z.unconsumed_tail or not z.eof:
            raise InputError(
                f"levels decompress to more than the grid's {total:,} cells", field="levels"
            )
    except (binascii.Error, zlib.error, UnicodeEncodeError, ValueError) as exc:
        raise InputError(f"cannot decode the levels ({exc})", field="levels") from None
    if len(raw) != total:
        raise InputError(f"levels hold {len(raw):,} cells, the grid has {total:,}", field="levels")
    if hashlib.sha256(raw).hexdigest() != lv.sha256:
        raise VerificationError(
            "the levels' sha256 does not match the recorded one", field="levels"
        )
    levels = np.frombuffer(raw, dtype=np.uint8)
    if levels.size and int(levels.max()) > steps + 1:
        raise InputError(f"a level exceeds N + 1 = {steps + 1}", field="levels")
    return levels


def open_monitor(
    envelope: bytes, trusted_keys: Sequence[Ed25519PublicKey] | None = None
) -> OpenedMonitor:
    """Verify and decode a monitor file's bytes (see the module doc)."""
    v = attest.verify(envelope, list(trusted_keys) if trusted_keys else None)
    st = v.statement
    if st.get("predicateType") != mm.MONITOR_PREDICATE_TYPE:
        raise InputError(
            f"predicateType is {st.get('predicateType')!r}, expected {mm.MONITOR_PREDICATE_TYPE}"
            " (is this a monitor file?)",
            field="monitor",
        )
    pred = st.get("predicate")
    if isinstance(pred, dict) and pred.get("schema_version") != mm.MONITOR_VERSION:
        raise InputError(
            f"monitor schema_version {pred.get('schema_version')!r} is not supported "
            f"(expected {mm.MONITOR_VERSION})",
            field="monitor.predicate.schema_version",
        )
    statement = validate(mm.MonitorStatement, st, what="monitor")
    p = statement.predicate
    if statement.subject[0].digest.get("sha256") != p.certificate.sha256:
        raise VerificationError(
            "the statement's subject is not the recorded certificate", field="subject"
        )
    if len(p.counts.per_level) != p.horizon.steps + 2:
        raise InputError("counts.per_level needs N + 2 entries", field="monitor.counts")
    levels = decode_levels(p.levels, p.grid.monitor_total, p.horizon.steps)
    if np.bincount(levels, minlength=p.horizon.steps + 2).tolist() != p.counts.per_level:
        raise InputError("the level counts do not match the levels", field="monitor.counts")
    return OpenedMonitor(v, p, levels)
