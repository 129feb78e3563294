"""Vehicle models as symbolic equations, the restricted expression parser, simulation, and the
symbolic cross-check of the built-in models against a first-principles derivation."""

from __future__ import annotations

from abfcert.systems.crosscheck import CrossCheckItem, CrossCheckResult, cross_check
from abfcert.systems.language import symbol
from abfcert.systems.models import (
    BUILTIN_MODELS,
    ModelSpec,
    dynamic_bicycle,
    get_model,
    kinematic_bicycle,
)
from abfcert.systems.parser import parse_expression
from abfcert.systems.printer import to_text
from abfcert.systems.simulate import rhs, rk4_step

__all__ = [
    "BUILTIN_MODELS",
    "CrossCheckItem",
    "CrossCheckResult",
    "ModelSpec",
    "cross_check",
    "dynamic_bicycle",
    "get_model",
    "kinematic_bicycle",
    "parse_expression",
    "rhs",
    "rk4_step",
    "symbol",
    "to_text",
]
