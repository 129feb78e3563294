"""Builders of small hand-made candidates for tests (plain dicts, validated by the schema)."""

from __future__ import annotations

import json
from typing import Any


def layer(weights: list[list[float]], bias: list[float], activation: str) -> dict[str, Any]:
    return {"weights": weights, "bias": bias, "activation": activation}


def quadratic_barrier(
    dims: list[str], radius: float = 1.0, rotation: float = 0.0
) -> dict[str, Any]:
    """B = r² − Σ x_i² as square-activation MLP (optionally a rotated first layer, 2D)."""
    import math

    n = len(dims)
    if n == 2 and rotation:
        c, s = math.cos(rotation), math.sin(rotation)
        w1 = [[c, -s], [s, c]]
    else:
        w1 = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
    return {
        "inputs": [{"source": d} for d in dims],
        "layers": [
            layer(w1, [0.0] * n, "square"),
            layer([[-1.0] * n], [radius * radius], "identity"),
        ],
    }


def custom_candidate(
    *,
    equations: dict[str, str],
    states: list[str],
    barrier: dict[str, Any],
    domain: tuple[list[float], list[float]],
    cells: list[int],
    unsafe: list[dict[str, Any]],
    initial: list[dict[str, Any]],
    controls: list[dict[str, Any]] | None = None,
    laws: dict[str, str] | None = None,
    controller: dict[str, Any] | None = None,
    disturbances: list[dict[str, Any]] | None = None,
    hidden: dict[str, Any] | None = None,
    dims: list[str] | None = None,
    name: str = "test",
    **extra: Any,
) -> dict[str, Any]:
    controls = controls or [{"name": "u", "lo": -1.0, "hi": 1.0}]
    ctrl = controller or {"kind": "analytic", "laws": laws or {c["name"]: "0" for c in controls}}
    d = {
        "schema_version": "abfcert/candidate/v1",
        "name": name,
        "system": {
            "model": "custom",
            "states": states,
            "controls": controls,
            "disturbances": disturbances or [],
            "equations": equations,
        },
        "controller": ctrl,
        "barrier": barrier,
        "domain": {"dims": dims or states, "lo": domain[0], "hi": domain[1]},
        "grid": {"cells": cells},
        "unsafe": unsafe,
        "initial": initial,
    }
    if hidden is not None:
        d["hidden"] = hidden
    d.update(extra)
    return d


def to_bytes(candidate: dict[str, Any]) -> bytes:
    return json.dumps(candidate, indent=1).encode()


def stable_linear_2d(cells: int = 40) -> dict[str, Any]:
    """ẋ = −x, ẏ = −y with B = 1 − x² − y²: L_f B = 2(x² + y²) > 0 on the circle."""
    return custom_candidate(
        equations={"x": "-x", "y": "-y"},
        states=["x", "y"],
        barrier=quadratic_barrier(["x", "y"]),
        domain=([-2.0, -2.0], [2.0, 2.0]),
        cells=[cells, cells],
        unsafe=[{"dims": ["x"], "lo": [1.5], "hi": [2.0]}],
        initial=[{"dims": ["x", "y"], "lo": [-0.2, -0.2], "hi": [0.2, 0.2]}],
    )
