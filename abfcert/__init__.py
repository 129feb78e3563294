"""abfcert: neural almost-barrier functions, certified in sound floating point.

Public API: :func:`check` (a candidate → :class:`Certificate`) and :func:`verify`.
"""

from __future__ import annotations

from typing import Any

__version__ = "0.1.0"

__all__ = ["Certificate", "__version__", "check", "verify"]


def __getattr__(name: str) -> Any:
    # lazy, so `import abfcert` stays cheap (the CLI sets BLAS threads before numpy loads)
    if name == "check":  # the callable checker package (see abfcert/check/__init__.py)
        import abfcert.check

        return abfcert.check
    if name in ("verify", "Certificate"):
        from abfcert import api

        return getattr(api, name)
    raise AttributeError(name)
