"""A paper-size kinematic candidate built without training (for benchmarks).

The controller is a 3→128→128→2 ReLU network (random hidden layers, least-squares output
layer) fitted to a Stanley-type law, exported exactly as a SAC actor would be (tanh squashing
to the actuator box). The barrier is a 3→256 tanh→1 network (random first layer, least-squares
output layer) fitted to the Lyapunov ellipsoid of ``certificates/example``. Seeded: the same
bytes every time. It stands in for a trained candidate until the learner ships one.
"""

from __future__ import annotations

import json

import numpy as np

from abfcert.systems.models import get_model

DOMAIN_LO = [-3.0, -1.0, 24.0]
DOMAIN_HI = [3.0, 1.0, 36.0]
U_LO = [-3.0, -0.5]  # a, delta
U_HI = [3.0, 0.5]


def _stanley(x: np.ndarray) -> np.ndarray:
    d, th, v = x.T
    delta = np.clip(-th - np.arctan(4.0 * d / v), -0.5, 0.5)
    a = np.clip(-0.5 * (v - 30.0), -3.0, 3.0)
    return np.stack([a, delta], axis=1)


def _ellipsoid(x: np.ndarray) -> np.ndarray:
    with open(_example_path(), "rb") as fh:
        ex = json.loads(fh.read())
    rows = np.array(ex["barrier"]["layers"][0]["weights"])
    z = np.column_stack([x[:, 0], x[:, 1], x[:, 2] - 30.0]) @ rows.T
    return 1.0 - (z**2).sum(axis=1)


def _example_path() -> str:
    from pathlib import Path

    return str(Path(__file__).resolve().parents[1] / "certificates" / "example" / "candidate.json")


def _layer(w: np.ndarray, b: np.ndarray, act: str) -> dict[str, object]:
    return {"weights": w.tolist(), "bias": b.tolist(), "activation": act}


def build(seed: int = 0, cells: tuple[int, int, int] = (150, 150, 33)) -> bytes:
    rng = np.random.default_rng(seed)
    lo, hi = np.array(DOMAIN_LO), np.array(DOMAIN_HI)
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    x = rng.uniform(lo, hi, (40_000, 3))
    xn = (x - centre) / half
    # controller: random ReLU features, least-squares head on atanh of the scaled action
    w1 = rng.normal(0, np.sqrt(2 / 3), (128, 3))
    b1 = rng.normal(0, 0.3, 128)
    w2 = rng.normal(0, np.sqrt(2 / 128), (128, 128))
    b2 = rng.normal(0, 0.1, 128)
    h = np.maximum(np.maximum(xn @ w1.T + b1, 0) @ w2.T + b2, 0)
    u = _stanley(x)
    ulo, uhi = np.array(U_LO), np.array(U_HI)
    target = np.arctanh(np.clip(2 * (u - ulo) / (uhi - ulo) - 1, -0.995, 0.995))
    hb = np.column_stack([h, np.ones(len(h))])
    sol = np.linalg.lstsq(hb, target, rcond=None)[0]
    w3, b3 = sol[:-1].T, sol[-1]
    # barrier: random tanh features, least-squares head on the ellipsoid
    v1 = rng.normal(0, 2.0, (256, 3))
    c1 = rng.normal(0, 1.0, 256)
    phi = np.tanh(xn @ v1.T + c1)
    pb = np.column_stack([phi, np.ones(len(phi))])
    bsol = np.linalg.lstsq(pb, _ellipsoid(x), rcond=None)[0]
    m = get_model("kinematic_bicycle")
    inputs = [
        {"source": n, "offset": float(c), "scale": float(s)}
        for n, c, s in zip(m.states, centre, half, strict=True)
    ]
    cand = {
        "schema_version": "abfcert/candidate/v1",
        "name": "synthetic-kinematic-paper-size",
        "description": "benchmark candidate: random-feature fits (see benchmarks/synthetic.py)",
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
        },
        "controller": {
            "kind": "mlp",
            "inputs": inputs,
            "layers": [_layer(w1, b1, "relu"), _layer(w2, b2, "relu"), _layer(w3, b3, "identity")],
            "output": {"squash": "tanh", "low": U_LO, "high": U_HI},
            "controls": ["a", "delta"],
        },
        "barrier": {
            "inputs": inputs,
            "layers": [_layer(v1, c1, "tanh"), _layer(bsol[None, :-1], bsol[-1:], "identity")],
        },
        "domain": {"dims": list(m.states), "lo": DOMAIN_LO, "hi": DOMAIN_HI},
        "grid": {"cells": list(cells)},
        "unsafe": [
            {"dims": ["d_e"], "lo": [2.5], "hi": [3.0]},
            {"dims": ["d_e"], "lo": [-3.0], "hi": [-2.5]},
        ],
        "initial": [
            {"dims": ["d_e", "theta_e", "v"], "lo": [-1.0, -0.2, 28.0], "hi": [1.0, 0.2, 32.0]}
        ],
        "mode": {
            "kind": "interval",
            "sampled": {
                "dt": 0.01,
                "jacobian_step": 0.001,
                "accel_bound": 5.0,
                "second_order_bound": 10.0,
            },
        },
    }
    return json.dumps(cand).encode()
