"""What every Dask worker must share with the machine that writes the certificate.

The certificate records this machine's checker version, dependency versions and environment
(with its fingerprint) as those that computed every bound; a recheck compares hex bounds only
when the fingerprint matches. A worker with another abfcert, numpy, Python or BLAS would make
that record false, so such a worker is refused, not used. abfcert's own source files are
compared by digest too: two development trees may both call themselves 0.1.0.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

import abfcert
from abfcert.check.environment import dependency_versions, environment


@functools.cache
def source_digest() -> str:
    """SHA-256 over abfcert's Python source files (relative paths and contents)."""
    root = Path(abfcert.__file__).resolve().parent
    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        h.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def identity() -> dict[str, str]:
    """This process's environment as the certificate records it, and the source digest."""
    deps = {f"{name} (dependency)": v for name, v in dependency_versions().items()}
    return {**environment(), **deps, "abfcert source": source_digest()[:16]}


def mismatch(mine: dict[str, str], theirs: dict[str, str]) -> str | None:
    """The first difference between two identities, in words, or None."""
    for key in sorted(set(mine) | set(theirs)):
        a, b = mine.get(key, "absent"), theirs.get(key, "absent")
        if a != b:
            return f"{key} {b} (this machine: {a})"
    return None
