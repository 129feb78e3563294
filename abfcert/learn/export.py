"""Exporters from torch modules to the candidate's JSON blocks (float64, exact casts).

Controller: SB3's deterministic SAC action is ``tanh(mu(latent_pi(obs)))`` rescaled to the
action box, on the observation ``(d_e, θ_e, v − 30)``; so the block is the input map
``{d_e: 0/1, θ_e: 0/1, v: 30/1}``, ``latent_pi``'s Linear+ReLU layers, ``mu`` with identity,
and tanh squashing onto the action space's bounds (the env then clips). float32 weights are
cast to float64 exactly: the certificate covers the serialized weights.

Barrier: :class:`abfcert.learn.barrier.BarrierNet` (normalisation, tanh layer, linear output).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from abfcert.learn.instance import CONTROLS, STATES
from abfcert.learn.sac import actor_layers, deterministic_actions, to_float64


def _layer(weight: np.ndarray, bias: np.ndarray, activation: str) -> dict[str, Any]:
    return {"weights": weight.tolist(), "bias": bias.tolist(), "activation": activation}


def _linear(linear: Any, activation: str) -> dict[str, Any]:
    return _layer(to_float64(linear.weight), to_float64(linear.bias), activation)


def controller_block(model: Any, target_speed: float) -> dict[str, Any]:
    """The deterministic actor of an SB3 ``SAC`` model as the candidate's controller."""
    layers = [_layer(w, b, act) for w, b, act in actor_layers(model)]
    space = model.action_space
    return {
        "kind": "mlp",
        "inputs": [
            {"source": "d_e", "offset": 0.0, "scale": 1.0},
            {"source": "theta_e", "offset": 0.0, "scale": 1.0},
            {"source": "v", "offset": float(target_speed), "scale": 1.0},
        ],
        "layers": layers,
        "output": {
            "squash": "tanh",
            "low": [float(x) for x in np.asarray(space.low, dtype=np.float64)],
            "high": [float(x) for x in np.asarray(space.high, dtype=np.float64)],
        },
        "controls": list(CONTROLS),
    }


def sb3_actions_float64(model: Any, states: np.ndarray, target_speed: float) -> np.ndarray:
    """SB3's deterministic actor run in float64 on states (the reference for tests), then the
    env's clip."""
    obs = np.atleast_2d(states).astype(np.float64) - np.array([0.0, 0.0, target_speed])
    low = model.action_space.low.astype(np.float64)
    high = model.action_space.high.astype(np.float64)
    return np.clip(deterministic_actions(model, obs), low, high)  # type: ignore[no-any-return]


def barrier_block(net: Any) -> dict[str, Any]:
    """A :class:`~abfcert.learn.barrier.BarrierNet` as the candidate's barrier block."""
    offset = to_float64(net.offset)
    scale = to_float64(net.scale)
    return {
        "inputs": [
            {"source": s, "offset": float(o), "scale": float(c)}
            for s, o, c in zip(STATES, offset, scale, strict=True)
        ],
        "layers": [_linear(net.hidden, "tanh"), _linear(net.out, "identity")],
    }
