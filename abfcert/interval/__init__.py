"""Outward-rounded float64 interval arithmetic and sound neural-network bounds."""

from __future__ import annotations

from abfcert.interval import elementary
from abfcert.interval.compiler import (
    Program,
    SideCondition,
    SideConditionResult,
    prove_side_conditions,
)
from abfcert.interval.core import Interval, add, div, hull, intersect, mul, pow_int, square, sub

__all__ = [
    "Interval",
    "Program",
    "SideCondition",
    "SideConditionResult",
    "add",
    "div",
    "elementary",
    "hull",
    "intersect",
    "mul",
    "pow_int",
    "prove_side_conditions",
    "square",
    "sub",
]
