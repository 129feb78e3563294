"""Build certificates/example/candidate.json: the hand-made quick-start example.

The kinematic bicycle (the paper's parameters) under a Stanley-type steering law
``δ = −θ_e − atan(k d_e / v)`` (k = 4) with speed regulation ``a = −0.5 (v − 30)``. The barrier
is the Lyapunov ellipsoid of the loop linearised at v = 30 (``AᵀP + PA = −Q``, Q = diag(1, 100),
scaled so its d_e semi-axis is 2 m) crossed with |v − 30| ≤ 4, written as a square-activation
network: ``B = 1 − Σ_i (u_iᵀ z)²`` with ``P = Σ λ_i u_i u_iᵀ`` and z = (d_e, θ_e). Run from the
repository root: ``python certificates/example/build.py``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from abfcert.systems.models import get_model

L, V, K, KV, Q = 2.9, 30.0, 4.0, 0.5, np.diag([1.0, 100.0])
OUT = Path(__file__).resolve().parent / "candidate.json"


def lyapunov(a: np.ndarray, q: np.ndarray) -> np.ndarray:
    """P with AᵀP + PA = −Q (vectorised Kronecker form)."""
    n = a.shape[0]
    m = np.kron(np.eye(n), a.T) + np.kron(a.T, np.eye(n))
    p = np.linalg.solve(m, -q.reshape(-1)).reshape(n, n)
    return 0.5 * (p + p.T)


def build() -> dict[str, object]:
    a = np.array([[0.0, V], [-K / L, -V / L]])
    p = lyapunov(a, Q)
    semi_d = np.sqrt(np.linalg.inv(p)[0, 0])
    p = p * (semi_d / 2.0) ** 2  # d_e semi-axis 2 m
    lam, u = np.linalg.eigh(p)
    rows = [
        [float(np.sqrt(lv) * u[0, i]), float(np.sqrt(lv) * u[1, i]), 0.0]
        for i, lv in enumerate(lam)
    ]
    rows.append([0.0, 0.0, 0.25])  # |v − 30| ≤ 4
    m = get_model("kinematic_bicycle")
    return {
        "schema_version": "abfcert/candidate/v1",
        "name": "example-kinematic-stanley",
        "description": (
            "Kinematic bicycle (the paper's parameters) under a Stanley-type steering law with "
            "speed regulation; the barrier is the Lyapunov ellipsoid of the linearised lateral loop "
            "(Q = diag(1, 100)) crossed with |v - 30| <= 4, written as a square-activation network. "
            "Hand-made example for the quick start (certificates/example/build.py)."
        ),
        "system": {
            "model": "kinematic_bicycle",
            "states": list(m.states),
            "controls": [
                {"name": "a", "lo": -3.0, "hi": 3.0},
                {"name": "delta", "lo": -0.5, "hi": 0.5},
            ],
            "disturbances": [{"name": "kappa", "lo": -0.01, "hi": 0.01}],
            "parameters": dict(m.parameters),
            "equations": dict(m.equations),
            "units": {
                "d_e": "m",
                "theta_e": "rad",
                "v": "m/s",
                "a": "m/s^2",
                "delta": "rad",
                "kappa": "1/m",
            },
        },
        "controller": {
            "kind": "analytic",
            "name": "stanley",
            "laws": {"delta": "-theta_e - atan(k*d_e/v)", "a": f"-{KV}*(v - 30)"},
            "parameters": {"k": K},
        },
        "barrier": {
            "inputs": [{"source": "d_e"}, {"source": "theta_e"}, {"source": "v", "offset": 30.0}],
            "layers": [
                {"weights": rows, "bias": [0.0, 0.0, 0.0], "activation": "square"},
                {"weights": [[-1.0, -1.0, -1.0]], "bias": [1.0], "activation": "identity"},
            ],
        },
        "domain": {
            "dims": ["d_e", "theta_e", "v"],
            "lo": [-3.0, -1.0, 24.0],
            "hi": [3.0, 1.0, 36.0],
        },
        "grid": {"cells": [75, 75, 12]},
        "unsafe": [
            {"dims": ["d_e"], "lo": [2.5], "hi": [3.0]},
            {"dims": ["d_e"], "lo": [-3.0], "hi": [-2.5]},
        ],
        "initial": [
            {"dims": ["d_e", "theta_e", "v"], "lo": [-0.5, -0.1, 29.0], "hi": [0.5, 0.1, 31.0]}
        ],
        "provenance": {
            "created_by": "abfcert developers",
            "command": "python certificates/example/build.py",
            "settings": {"stanley_gain": K, "speed_gain": KV, "lyapunov_q": "diag(1,100)"},
        },
    }


if __name__ == "__main__":
    OUT.write_text(json.dumps(build(), indent=1) + "\n")
    print(f"wrote {OUT}")
