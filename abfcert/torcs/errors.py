"""TORCS failures: one clear line each, mapped to exit code 1 (a run that failed)."""

from __future__ import annotations

from abfcert.errors import EXIT_FAILED, AbfcertError


class TorcsError(AbfcertError):
    """TORCS is missing, crashed, timed out or refused a request."""

    exit_code = EXIT_FAILED


class TorcsMissing(TorcsError):
    """TORCS or our robot is not installed: run ``abfcert torcs setup``."""
