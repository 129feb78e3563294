"""The per-cell decisions, as recorded (one byte per base cell, C order, in the certificate).

``BOUNDARY`` is the classification's mark for a boundary candidate before its Lie bound is
known; it shares its code with ``CERTIFIED``, which every candidate becomes unless it is left
``UNDECIDED`` or proved a ``VIOLATION``."""

from __future__ import annotations

OUTSIDE, INSIDE, CERTIFIED, UNDECIDED, VIOLATION = 0, 1, 2, 3, 4
BOUNDARY = CERTIFIED
STATUS_NAMES = ("outside", "inside", "certified", "undecided", "violation")
