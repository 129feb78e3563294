"""Hand-built evaluation files (``abfcert evaluate``'s JSON) for the report tests: valid by
the schema, of a given candidate, with or without the drawing data newer files carry."""

from __future__ import annotations

import copy
import hashlib
import json
import math
from typing import Any

from abfcert.schema.evaluation import EVALUATION_VERSION


def _rate(count: int, n: int) -> dict[str, Any]:
    z = 1.959963984540054
    p = count / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return {
        "count": count,
        "n": n,
        "share": p,
        "ci_low": max(0.0, mid - half),
        "ci_high": min(1.0, mid + half),
    }


def _spiral(r0: float, turns: float, shrink: float, k: int = 60) -> list[list[float]]:
    out = []
    for i in range(k):
        a = 2 * math.pi * turns * i / (k - 1)
        r = r0 * (shrink ** (i / (k - 1)))
        out.append([r * math.cos(a), r * math.sin(a)])
    return out


def controller(name: str, escaped: int, n: int, *, drawing: bool = True) -> dict[str, Any]:
    c: dict[str, Any] = {
        "name": name,
        "description": f"the {name} law (hand-built test data)",
        "scenarios": [
            {
                "kappa": mode,
                "escaped": _rate(escaped if mode == "worst" else escaped // 2, n),
                "unsafe": _rate(1 if mode == "worst" else 0, n),
                "left_domain": _rate(0, n),
            }
            for mode in ("random", "worst")
        ],
        "tracking": {
            "mean_abs_d_e": 0.12,
            "max_abs_d_e": 0.5,
            "mean_abs_theta_e": 0.01,
            "max_abs_theta_e": 0.09,
            "mean_abs_dv": 0.2,
            "max_abs_dv": 1.0,
            "failed": False,
        },
        "solve_times": {"calls": 300, "median": 4e-5, "p95": 6e-5, "max": 1e-4, "failures": 0},
    }
    if drawing:
        grow = 1.6 if escaped else 0.4
        c["samples"] = [
            {
                "kappa": mode,
                "points": _spiral(0.3 + 0.1 * j, 0.8, grow),
                "escaped": bool(escaped) and j == 0,
                "steps": 300,
            }
            for mode in ("random", "worst")
            for j in range(3)
        ]
        t = [0.01 * i for i in range(0, 201, 4)]
        c["trace"] = {
            "t": t,
            "d_e": [0.5 * math.exp(-3 * s) for s in t],
            "theta_e": [-0.05 * math.exp(-2 * s) * math.sin(5 * s) for s in t],
            "dv": [math.exp(-2 * s) for s in t],
        }
    return c


def hand_evaluation(
    candidate: bytes, dims: list[str], *, drawing: bool = True, n: int = 50
) -> dict[str, Any]:
    """An evaluation of ``candidate`` (its sha256) over barrier dims ``dims`` (= its states)."""
    doc: dict[str, Any] = {
        "schema_version": EVALUATION_VERSION,
        "candidate_name": json.loads(candidate)["name"],
        "candidate_sha256": hashlib.sha256(candidate).hexdigest(),
        "system": "test",
        "states": list(dims),
        "barrier_dims": list(dims),
        "n_trajectories": n,
        "seconds": 3.0,
        "dt": 0.01,
        "seed": 0,
        "initial_states": "uniform over the barrier's domain, kept where B ≥ 0",
        "path": {
            "breaks": [50.0, 120.0],
            "kappa": [0.0, 0.01],
            "x0": [0.5] + [0.0] * (len(dims) - 1),
        },
        "controllers": [
            controller("neural", 0, n, drawing=drawing),
            controller("stanley", 7, n, drawing=drawing),
            controller("mpc", 3, n, drawing=drawing),
        ],
        "wall_seconds": 1.5,
        "versions": {"abfcert": "test"},
    }
    if drawing:
        doc["reference"] = [0.0] * len(dims)
    return doc


def old_format(doc: dict[str, Any]) -> dict[str, Any]:
    """The same evaluation as files written before the drawing data existed."""
    out = copy.deepcopy(doc)
    out.pop("reference", None)
    for c in out["controllers"]:
        c.pop("samples", None)
        c.pop("trace", None)
    return out


def to_bytes(doc: dict[str, Any]) -> bytes:
    return json.dumps(doc, indent=1).encode()
