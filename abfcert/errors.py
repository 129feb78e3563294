"""The one errors module.

Every failure a user can meet is one of these, carries a one-line message, and maps to a
documented exit code: 2 for bad input (malformed, hostile or ill-posed files), 1 for a
verification that ran and failed. Nothing else should escape the command line.
"""

from __future__ import annotations

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2


class AbfcertError(Exception):
    """Base class; ``exit_code`` is what the CLI returns."""

    exit_code = EXIT_BAD_INPUT

    def __init__(self, message: str, *, field: str | None = None) -> None:
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}" if field else message)

    def one_line(self) -> str:
        """The message as one line, for the terminal."""
        return " ".join(str(self).split())


class InputError(AbfcertError):
    """A file or argument is malformed, hostile or ill-posed (exit 2)."""


class ExpressionError(InputError):
    """An equation string uses something outside the whitelist or does not parse."""


class IllDefinedModelError(InputError):
    """A side condition (division, pole, function domain) could not be proved over the domain."""


class VerificationError(AbfcertError):
    """A certificate check ran and failed (exit 1)."""

    exit_code = EXIT_FAILED


class SignatureError(VerificationError):
    """The signature over the exact payload bytes does not verify."""


class ClusterError(AbfcertError):
    """A Dask cluster cannot run the check: unreachable, without workers, in another
    environment, or it kept losing a task (exit 2; no certificate is written)."""
