"""One audited fact about a certificate: a name, whether it holds, and what was compared."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Finding:
    name: str
    passed: bool
    detail: str
