"""The checker's environment: versions, the CPU and a fingerprint. Hex bounds from another
machine are only compared when the fingerprints match: BLAS kernels and numpy's SIMD loops
(chosen at run time from the CPU's features) round differently. Measured: the same versions
on an AVX-512 AMD EPYC and on the machine that made the shipped certificates gave different
hex bounds (and identical decisions), so the CPU model and numpy's dispatched SIMD targets are
part of the fingerprint."""

from __future__ import annotations

import hashlib
import importlib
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


def _simd() -> str:
    """numpy's SIMD dispatch targets that this CPU runs (its ufunc loops pick among them)."""
    try:
        um = importlib.import_module("numpy._core._multiarray_umath")  # numpy's own record
        found: dict[str, bool] = um.__cpu_features__
        return " ".join(t for t in um.__cpu_dispatch__ if found.get(t)) or "none"
    except Exception:  # pragma: no cover - numpy builds differ
        return "unknown"


def _cpu() -> str:
    """The CPU model (which also picks OpenBLAS's kernel), as the OS names it."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def environment() -> dict[str, str]:
    return {
        "python": platform.python_version(),
        "implementation": platform.python_implementation(),
        "machine": platform.machine(),
        "system": platform.system(),
        "cpu": _cpu(),
        "simd": _simd(),
        "blas": _blas(),
        "numpy": np.__version__,
        "abfcert": abfcert.__version__,
    }


def fingerprint(env: dict[str, str]) -> str:
    return hashlib.sha256(json.dumps(env, sort_keys=True).encode()).hexdigest()
