"""A Dask scheduler address, checked before any work: its form, then that something listens.

Dask's own client retries a refused connection until its timeout and then reports a
multi-line error; checking the form and probing the port first gives one line at once.
"""

from __future__ import annotations

import socket
from urllib.parse import urlsplit

from abfcert.errors import InputError

SCHEMES = ("tcp", "tls", "ws", "wss")
"""Dask's network transports (``inproc`` and ``ucx`` are not for a separate cluster)."""
PROBE_SECONDS = 5.0


def parse_scheduler(address: str) -> tuple[str, str, int]:
    """``(normalised address, host, port)`` of ``tcp://HOST:PORT`` (or another of
    :data:`SCHEMES`; a bare ``HOST:PORT`` means tcp). One-line error when malformed."""
    text = address.strip()
    full = text if "://" in text else f"tcp://{text}"
    try:
        parts = urlsplit(full)
        port = parts.port
    except ValueError as exc:
        raise InputError(
            f"{address!r} is not a scheduler address ({exc})", field="--scheduler"
        ) from None
    if parts.scheme not in SCHEMES:
        raise InputError(
            f"{address!r}: the scheme must be one of {', '.join(SCHEMES)} (e.g. tcp://HOST:8786)",
            field="--scheduler",
        )
    if not parts.hostname or port is None or parts.path not in ("", "/"):
        raise InputError(
            f"{address!r} is not of the form {parts.scheme}://HOST:PORT", field="--scheduler"
        )
    host = parts.hostname
    shown = f"[{host}]" if ":" in host else host
    return f"{parts.scheme}://{shown}:{port}", host, port


def probe(address: str, host: str, port: int, seconds: float = PROBE_SECONDS) -> None:
    """Refuse in one line unless something accepts a TCP connection at ``host:port``."""
    try:
        with socket.create_connection((host, port), timeout=seconds):
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise InputError(
            f"cannot reach a Dask scheduler at {address}: {reason}", field="--scheduler"
        ) from None
