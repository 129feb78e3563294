"""Reports from bytes and files: a signed certificate (DSSE envelope), optionally its candidate.

The envelope is verified before anything in it is read (:func:`abfcert.attest.verify`). One
case is rendered without a verified signature: an envelope signed by a key the caller did not
give (``check --report`` with the user's own key, or a reviewer without the issuer's public
key). Its payload is still parsed strictly, and the report says in its banner that the
signature was **not verified**. A signature that does not verify, or any other failed check,
is an error and no report is written. The candidate is used only if its SHA-256 is the one
the certificate records.

Shipped examples live one folder per system under ``certificates/``; in each folder a
certificate ``certificate.json`` (or ``<name>.cert.json``) gets its report ``report.html``
(or ``<name>.report.html``), drawn with ``candidate.json`` (or ``<name>.candidate.json``, else
the folder's ``candidate.json``: several certificates of one candidate) when that file is
there. :func:`regenerate` rewrites them all.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey

from abfcert.attest import Check, parse_envelope, verify
from abfcert.attest.canonical import parse_json
from abfcert.errors import InputError, VerificationError
from abfcert.interval.quiet import quietly
from abfcert.report.evaluation import EvaluationView
from abfcert.report.monitor import MonitorView
from abfcert.report.render import ReportInfo, parse_statement, render_report
from abfcert.report.signature import SignatureInfo
from abfcert.schema import load_candidate, read_bytes, sha256_hex
from abfcert.schema.candidate import Candidate, Trajectory

CERT_SUFFIX = ".cert.json"
UNKNOWN_KEY_STATUS = "NOT VERIFIED: the public key of the signing key was not given"


def _unverified(envelope: bytes) -> tuple[dict[str, Any], SignatureInfo]:
    env = parse_envelope(envelope)
    parsed, duplicates = parse_json(env.payload_bytes())
    if duplicates or not isinstance(parsed, dict):
        raise InputError("certificate payload is not a JSON object without duplicate keys")
    keyid = env.signatures[0].keyid
    return parsed, SignatureInfo(
        UNKNOWN_KEY_STATUS, keyid, trusted=False, example_key=False, verified=False
    )


def open_envelope(
    envelope: bytes,
    trusted_keys: Sequence[Ed25519PublicKey] | None = None,
    *,
    allow_unknown_key: bool = True,
) -> tuple[dict[str, Any], SignatureInfo]:
    """The statement of a certificate and what its signature established (see module doc)."""
    try:
        v = verify(envelope, trusted_keys)
    except VerificationError as exc:
        if exc.field != Check.KEY_ID or not allow_unknown_key:
            raise
        return _unverified(envelope)
    return v.statement, SignatureInfo.from_verified(v)


def matching_candidate(data: bytes, recorded: str) -> Candidate:
    """The candidate bytes, refused unless their SHA-256 is ``recorded`` (the certificate's)."""
    digest = sha256_hex(data)
    if digest != recorded:
        raise InputError(
            f"the candidate is not the certified one (sha256 {digest}, "
            f"the certificate records {recorded})",
            field="candidate",
        )
    return load_candidate(data)


@quietly
def report_from_envelope(
    envelope: bytes,
    candidate: bytes | None,
    path: Path,
    *,
    trusted_keys: Sequence[Ed25519PublicKey] | None = None,
    allow_unknown_key: bool = True,
    trajectories: Sequence[Trajectory] = (),
    monitor: MonitorView | None = None,
    evaluation: EvaluationView | None = None,
) -> ReportInfo:
    """Open ``envelope``, check ``candidate`` against it, and write the report to ``path``.

    ``trusted_keys``: public keys to verify against (without them only the example key is
    known); ``allow_unknown_key``: render, marked NOT VERIFIED, when the signing key is not
    among them (otherwise that is a :class:`VerificationError`)."""
    statement, sig = open_envelope(envelope, trusted_keys, allow_unknown_key=allow_unknown_key)
    recorded = parse_statement(statement).candidate.sha256
    cand = matching_candidate(candidate, recorded) if candidate is not None else None
    return render_report(
        statement,
        candidate=cand,
        signature=sig,
        out_path=Path(path),
        candidate_sha256=recorded if cand is not None else None,
        trajectories=trajectories,
        monitor=monitor,
        evaluation=evaluation,
    )


def report_from_files(
    certificate: Path,
    out_path: Path,
    *,
    candidate: Path | None = None,
    trusted_keys: Sequence[Ed25519PublicKey] | None = None,
) -> ReportInfo:
    """:func:`report_from_envelope` on files."""
    env = read_bytes(certificate, what="certificate")
    cand = read_bytes(candidate, what="candidate") if candidate is not None else None
    return report_from_envelope(env, cand, out_path, trusted_keys=trusted_keys)


def shipped_layout(cert: Path) -> tuple[Path | None, Path]:
    """The candidate (if present) and report paths that go with a shipped certificate."""
    if cert.name == "certificate.json":
        cand, out = cert.with_name("candidate.json"), cert.with_name("report.html")
    else:
        stem = cert.name.removesuffix(CERT_SUFFIX)
        cand, out = cert.with_name(f"{stem}.candidate.json"), cert.with_name(f"{stem}.report.html")
        if not cand.is_file():  # several certificates of the folder's one candidate
            cand = cert.with_name("candidate.json")
    return (cand if cand.is_file() else None), out


def shipped_certificates(root: Path) -> list[Path]:
    found = [*root.rglob("certificate.json"), *root.rglob(f"*{CERT_SUFFIX}")]
    return sorted(p for p in found if p.is_file())


def regenerate(
    root: Path, trusted_keys: Sequence[Ed25519PublicKey] | None = None
) -> list[ReportInfo]:
    """Rewrite the report of every certificate under ``root`` (see the module doc)."""
    out = []
    for cert in shipped_certificates(root):
        cand, report = shipped_layout(cert)
        out.append(report_from_files(cert, report, candidate=cand, trusted_keys=trusted_keys))
    return out
