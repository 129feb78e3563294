"""Small hand-made kinematic candidates for the learner's tests."""

from __future__ import annotations

from typing import Any

from abfcert.learn.instance import Instance


def linear_controller(
    k_d: float = 0.026, k_theta: float = 0.62, k_v: float = 0.5
) -> dict[str, Any]:
    """δ = 0.5 tanh(−k_d d_e − k_θ θ_e), a = 3 tanh(−k_v (v − 30)) as a ReLU MLP
    (x = relu(x) − relu(−x))."""
    w1 = [[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0], [0, 0, 1.0], [0, 0, -1.0]]
    w2 = [[0, 0, 0, 0, -k_v, k_v], [-k_d, k_d, -k_theta, k_theta, 0, 0]]
    return {
        "kind": "mlp",
        "inputs": [
            {"source": "d_e", "offset": 0.0, "scale": 1.0},
            {"source": "theta_e", "offset": 0.0, "scale": 1.0},
            {"source": "v", "offset": 30.0, "scale": 1.0},
        ],
        "layers": [
            {
                "weights": [[float(x) for x in r] for r in w1],
                "bias": [0.0] * 6,
                "activation": "relu",
            },
            {
                "weights": [[float(x) for x in r] for r in w2],
                "bias": [0.0, 0.0],
                "activation": "identity",
            },
        ],
        "output": {"squash": "tanh", "low": [-3.0, -0.5], "high": [3.0, 0.5]},
        "controls": ["a", "delta"],
    }


def box_barrier(
    half: tuple[float, float, float] = (1.8, 0.45, 4.5), sharpness: float = 4.0, shear: float = 0.0
) -> dict[str, Any]:
    """A smooth box-shaped tanh barrier: with z_i the normalised coordinates (z_θ reads
    θ_e + shear·d_e), ``B = 1/2 − Σ_{i,±} (1 + tanh(s(±z_i − 1)))/2``: about 1/2 inside
    |z_i| < 1, negative beyond any face."""
    rows, bias = [], []
    for i, h in enumerate(half):
        row = [0.0, 0.0, 0.0]
        row[i] = 1.0 / h
        if i == 1:
            row[0] = shear / h
        for sign in (1.0, -1.0):
            rows.append([sign * sharpness * x for x in row])
            bias.append(-sharpness)
    return {
        "inputs": [
            {"source": "d_e", "offset": 0.0, "scale": 1.0},
            {"source": "theta_e", "offset": 0.0, "scale": 1.0},
            {"source": "v", "offset": 30.0, "scale": 1.0},
        ],
        "layers": [
            {"weights": rows, "bias": bias, "activation": "tanh"},
            {
                "weights": [[-0.5] * len(rows)],
                "bias": [0.5 - 0.5 * len(rows)],
                "activation": "identity",
            },
        ],
    }


def small_instance(cells: tuple[int, int, int] = (30, 30, 8)) -> Instance:
    return Instance(grid=cells)


def dynamic_linear_controller(
    k_d: float = 0.4,
    k_theta: float = 1.5,
    k_r: float = 0.5,
    k_kappa: float = 13.7,
    k_v: float = 0.5,
) -> dict[str, Any]:
    """For the dynamic instance: δ = 0.5 tanh(−k_d d_e − k_θ θ_e − k_r r + k_κ κ),
    a = 3 tanh(−k_v (v_x − 10)), as a ReLU MLP over (d_e, θ_e, v_x − 10, v_y, r, κ)
    (x = relu(x) − relu(−x)); keeps ~97 % of the training rollouts on the road."""
    sources = ("d_e", "theta_e", "v_x", "v_y", "r", "kappa")
    w1 = []
    for i in range(len(sources)):
        for sign in (1.0, -1.0):
            row = [0.0] * len(sources)
            row[i] = sign
            w1.append(row)
    gains = [-k_d, -k_theta, 0.0, 0.0, -k_r, k_kappa]
    steer = [g * s for g in gains for s in (1.0, -1.0)]
    accel = [0.0] * (2 * len(sources))
    accel[4], accel[5] = -k_v, k_v
    return {
        "kind": "mlp",
        "inputs": [
            {"source": s, "offset": 10.0 if s == "v_x" else 0.0, "scale": 1.0} for s in sources
        ],
        "layers": [
            {"weights": w1, "bias": [0.0] * len(w1), "activation": "relu"},
            {"weights": [accel, steer], "bias": [0.0, 0.0], "activation": "identity"},
        ],
        "output": {"squash": "tanh", "low": [-3.0, -0.5], "high": [3.0, 0.5]},
        "controls": ["a", "delta"],
    }
