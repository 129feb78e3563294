"""abfcert: neural almost-barrier functions, certified in sound floating point."""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__"]
