"""in-toto Statement v1: what a signed abfcert certificate says, and about which file.

A statement binds a predicate (here: the checker's results) to its subject (the candidate
file, named and identified by its SHA-256 digest):

    {"_type": "https://in-toto.io/Statement/v1",
     "subject": [{"name": n, "digest": {"sha256": h}}],
     "predicateType": t, "predicate": {...}}

``statement_problem`` states the structural rules of the in-toto specification that a
consumer relies on; it returns a description of the first rule broken, or ``None``.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

from abfcert.errors import InputError

STATEMENT_TYPE = "https://in-toto.io/Statement/v1"
"""The ``_type`` of an in-toto Statement v1."""

_SHA256 = re.compile(r"[0-9a-f]{64}")


def make_statement(
    subject_name: str,
    subject_sha256: str,
    predicate_type: str,
    predicate: Mapping[str, Any],
) -> dict[str, Any]:
    """An in-toto Statement v1 about one subject; :class:`InputError` for a malformed field.

    ``subject_sha256`` is the subject's SHA-256 as 64 lowercase hex digits.
    """
    if not isinstance(subject_name, str) or not subject_name:
        raise InputError("statement: subject name must be a non-empty string")
    if not isinstance(subject_sha256, str) or not _SHA256.fullmatch(subject_sha256):
        raise InputError("statement: subject sha256 must be 64 lowercase hex digits")
    if not isinstance(predicate_type, str) or not predicate_type:
        raise InputError("statement: predicate type must be a non-empty string")
    if not isinstance(predicate, Mapping):
        raise InputError("statement: predicate must be a JSON object")
    return {
        "_type": STATEMENT_TYPE,
        "subject": [{"name": subject_name, "digest": {"sha256": subject_sha256}}],
        "predicateType": predicate_type,
        "predicate": dict(predicate),
    }


def statement_problem(obj: object) -> str | None:
    """The first way ``obj`` fails to be an in-toto Statement v1, or ``None`` if it is one.

    Checked: a JSON object whose ``_type`` is :data:`STATEMENT_TYPE`; ``subject`` a non-empty
    list of objects, each with a non-empty ``digest`` object of string values and, if present,
    a string ``name``; ``predicateType`` a non-empty string; ``predicate``, if present, an
    object. Unknown fields are allowed, as the specification requires of consumers.
    """
    if not isinstance(obj, Mapping):
        return f"payload is a JSON {_kind(obj)}, not an object"
    kind = obj.get("_type")
    if kind != STATEMENT_TYPE:
        return f"_type is {_show(kind)}, expected {STATEMENT_TYPE!r}"
    subjects = obj.get("subject")
    if not isinstance(subjects, list) or not subjects:
        return "subject must be a non-empty list"
    for i, subject in enumerate(subjects):
        problem = _subject_problem(subject)
        if problem is not None:
            return f"subject[{i}]: {problem}"
    predicate_type = obj.get("predicateType")
    if not isinstance(predicate_type, str) or not predicate_type:
        return "predicateType must be a non-empty string"
    if "predicate" in obj and not isinstance(obj["predicate"], Mapping):
        return "predicate must be a JSON object"
    return None


def _subject_problem(subject: object) -> str | None:
    if not isinstance(subject, Mapping):
        return "must be an object"
    if "name" in subject and not isinstance(subject["name"], str):
        return "name must be a string"
    digest = subject.get("digest")
    if not isinstance(digest, Mapping) or not digest:
        return "digest must be a non-empty object"
    if not all(isinstance(k, str) and isinstance(v, str) for k, v in digest.items()):
        return "digest values must be strings"
    return None


def _kind(obj: object) -> str:
    names = {list: "array", str: "string", int: "number", float: "number", bool: "boolean"}
    return "null" if obj is None else names.get(type(obj), type(obj).__name__)


def _show(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."
