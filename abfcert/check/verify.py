"""Auditing a certificate file: signature over the exact bytes, schema, candidate hash, the
internal arithmetic, and optionally a full re-check that compares per-cell decisions and ε and
re-proves the recorded witnesses and zero points (hex bounds only on a matching environment).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey

from abfcert import attest
from abfcert.check.audit import arithmetic
from abfcert.check.findings import Finding
from abfcert.check.pool import Progress
from abfcert.check.recheck import recheck
from abfcert.errors import InputError, VerificationError
from abfcert.schema import certificate as cm
from abfcert.schema import sha256_hex, validate


@dataclass
class VerifyReport:
    findings: list[Finding] = field(default_factory=list)
    keyid: str = ""
    key_trusted: bool = False
    example_key: bool = False
    predicate: cm.Predicate | None = None
    statement: dict[str, object] | None = None

    @property
    def ok(self) -> bool:
        return all(f.passed for f in self.findings)

    def add(self, name: str, passed: bool, detail: str) -> None:
        self.findings.append(Finding(name, passed, detail))


def open_certificate(
    envelope: bytes, trusted: list[Ed25519PublicKey] | None
) -> tuple[attest.Verified, cm.Predicate]:
    """Signature first (over the exact bytes), then the schema."""
    v = attest.verify(envelope, trusted)
    st = v.statement
    if st.get("predicateType") != cm.PREDICATE_TYPE:
        raise VerificationError(
            f"predicateType is {st.get('predicateType')!r}, expected {cm.PREDICATE_TYPE}",
            field="schema",
        )
    pred = st.get("predicate")
    if isinstance(pred, dict) and pred.get("schema_version") != cm.CERTIFICATE_VERSION:
        raise InputError(
            f"certificate schema_version {pred.get('schema_version')!r} is not supported (expected {cm.CERTIFICATE_VERSION})",
            field="certificate.predicate.schema_version",
        )
    try:
        statement = validate(cm.Statement, st, what="certificate")
    except InputError as exc:
        raise VerificationError(exc.message, field=exc.field or "schema") from None
    return v, statement.predicate


def verify_certificate(
    envelope: bytes,
    *,
    candidate: bytes | None = None,
    pubkey: Ed25519PublicKey | None = None,
    do_recheck: bool = False,
    workers: int = 1,
    transitions: bytes | None = None,
    progress: Progress | None = None,
    recheck_sample: int = 0,
    sample_seed: int = 0,
) -> VerifyReport:
    """All the checks; failures are findings (the report says which), bad input raises.
    ``recheck_sample`` > 0 re-runs that many seeded boundary cells instead of the whole check
    (:mod:`abfcert.check.recheck_sample`)."""
    if do_recheck and recheck_sample:
        raise InputError("--recheck and --recheck-sample: choose one")
    if (do_recheck or recheck_sample) and candidate is None:
        raise InputError("--recheck needs the candidate (--candidate)")
    rep = VerifyReport()
    try:
        v, pred = open_certificate(envelope, [pubkey] if pubkey is not None else None)
    except VerificationError as exc:
        rep.add(str(exc.field or "signature"), False, exc.message)
        return rep
    rep.keyid, rep.key_trusted, rep.example_key = v.keyid, v.key_trusted, v.is_example_key
    rep.predicate, rep.statement = pred, v.statement
    rep.add("signature", True, f"Ed25519 over the exact payload bytes, key {v.keyid[:16]}…")
    rep.add("schema", True, f"{cm.CERTIFICATE_VERSION} in an in-toto Statement v1")
    subj = v.statement.get("subject")
    digest = None
    if isinstance(subj, list) and subj and isinstance(subj[0], dict):
        digest = subj[0].get("digest", {}).get("sha256")
    rep.add(
        "subject",
        digest == pred.candidate.sha256,
        "statement subject digest equals the predicate's candidate digest",
    )
    if candidate is not None:
        h = sha256_hex(candidate)
        rep.add(
            "candidate hash",
            h == pred.candidate.sha256,
            f"sha256 {h[:16]}… {'matches' if h == pred.candidate.sha256 else 'differs from'} the certificate",
        )
    for f in arithmetic(pred):
        rep.findings.append(f)
    if recheck_sample and rep.ok and candidate is not None:
        from abfcert.check.recheck_sample import recheck_sample as rerun_sample

        try:
            rep.findings += rerun_sample(pred, candidate, recheck_sample, seed=sample_seed)
        except VerificationError as exc:
            rep.add("recheck sample", False, exc.one_line())
    if do_recheck and candidate is not None and rep.ok:
        try:
            rep.findings += recheck(
                pred, candidate, workers=workers, transitions=transitions, progress=progress
            )
        except VerificationError as exc:  # bad input (InputError) propagates: exit 2
            rep.add("recheck", False, exc.one_line())
    return rep
