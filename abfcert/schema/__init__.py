"""The public file formats: candidates, certificates, monitors, transition and query sets."""

from __future__ import annotations

from abfcert.schema.candidate import CANDIDATE_VERSION, Candidate
from abfcert.schema.certificate import CERTIFICATE_VERSION, PREDICATE_TYPE, Predicate, Statement
from abfcert.schema.io import parse_json, read_bytes, sha256_hex, validate
from abfcert.schema.transitions import QuerySet, TransitionSet

__all__ = [
    "CANDIDATE_VERSION",
    "CERTIFICATE_VERSION",
    "PREDICATE_TYPE",
    "Candidate",
    "Predicate",
    "QuerySet",
    "Statement",
    "TransitionSet",
    "load_candidate",
    "parse_json",
    "read_bytes",
    "sha256_hex",
    "validate",
]


def load_candidate(data: bytes) -> Candidate:
    """Parse and validate candidate bytes (structural validation; errors name the field)."""
    obj = parse_json(data, what="candidate")
    if isinstance(obj, dict) and obj.get("schema_version") not in (None, CANDIDATE_VERSION):
        from abfcert.errors import InputError

        raise InputError(
            f"unsupported schema_version {obj.get('schema_version')!r} (expected {CANDIDATE_VERSION})",
            field="candidate.schema_version",
        )
    return validate(Candidate, obj, what="candidate")
