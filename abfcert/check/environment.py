"""The checker's environment: versions and a fingerprint. Hex bounds from another machine are
only compared when the fingerprints match (BLAS kernels and libm may round differently)."""

from __future__ import annotations

import hashlib
import json
import platform
from importlib import metadata

import numpy as np

import abfcert

DEPENDENCIES = ("numpy", "mpmath", "sympy", "pydantic", "cryptography", "rfc8785")


def dependency_versions() -> dict[str, str]:
    out = {}
    for name in DEPENDENCIES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:  # pragma: no cover
            out[name] = "absent"
    return out


def _blas() -> str:
    try:
        cfg = np.show_config(mode="dicts")
        blas = cfg.get("Build Dependencies", {}).get("blas", {})
        return f"{blas.get('name', '?')} {blas.get('version', '?')}"
    except Exception:  # pragma: no cover - numpy builds differ
        return "unknown"


def environment() -> dict[str, str]:
    return {
        "python": platform.python_version(),
        "implementation": platform.python_implementation(),
        "machine": platform.machine(),
        "system": platform.system(),
        "blas": _blas(),
        "numpy": np.__version__,
        "abfcert": abfcert.__version__,
    }


def fingerprint(env: dict[str, str]) -> str:
    return hashlib.sha256(json.dumps(env, sort_keys=True).encode()).hexdigest()
