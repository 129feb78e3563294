"""From a certificate and its candidate to a signed monitor file, end to end."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey

from abfcert import attest
from abfcert.monitor.build import Progress, Reachability, compute_levels
from abfcert.monitor.settings import MonitorSettings
from abfcert.monitor.source import Source, open_source
from abfcert.monitor.statement import build_predicate, make_statement
from abfcert.schema import monitor as mm


@dataclass(frozen=True)
class MonitorBuild:
    """A finished build: the statement (payload), its predicate, the levels and the source."""

    statement: dict[str, Any]
    predicate: mm.MonitorPredicate
    reach: Reachability
    source: Source


def make_monitor(
    certificate: bytes,
    candidate: bytes,
    settings: MonitorSettings,
    *,
    trusted_keys: Sequence[Ed25519PublicKey] | None = None,
    progress: Progress | None = None,
) -> MonitorBuild:
    """Verify the certificate (and the candidate against it), compute the levels, and assemble
    the statement. Nothing is signed or written here."""
    t0 = time.perf_counter()
    src = open_source(certificate, candidate, trusted_keys)
    reach = compute_levels(src.candidate_bytes, src.status, settings, progress)
    pred = build_predicate(src, reach, settings, time.perf_counter() - t0)
    return MonitorBuild(make_statement(src, pred), pred, reach, src)


def sign_monitor(build: MonitorBuild, key: Ed25519PrivateKey, path: Path | None = None) -> bytes:
    """The DSSE envelope bytes of the build's statement; written atomically to ``path``."""
    envelope = attest.sign(build.statement, key)
    if path is not None:
        attest.write_atomic(path, envelope)
    return envelope
