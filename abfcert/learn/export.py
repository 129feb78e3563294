"""Exporters from torch modules to the candidate's JSON blocks (float64, exact casts).

Controller: SB3's deterministic SAC action is ``tanh(mu(latent_pi(obs)))`` rescaled to the
action box, on the instance's observation (kinematic ``(d_e, θ_e, v − 30)``; dynamic
``(d_e, θ_e, v_x − 10, v_y, r, κ)``); so the block is the input map (offset = the target speed
for the speed, 0 otherwise; scale 1), ``latent_pi``'s Linear+ReLU layers, ``mu`` with
identity, and tanh squashing onto the action space's bounds (the env then clips). float32
weights are cast to float64 exactly: the certificate covers the serialized weights.

Barrier: :class:`abfcert.learn.barrier.BarrierNet` (normalisation, tanh layer, linear output).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from abfcert.learn.instance import CONTROLS, KAPPA, KINEMATIC, STATES, Instance
from abfcert.learn.sac import actor_layers, deterministic_actions, to_float64


def _layer(weight: np.ndarray, bias: np.ndarray, activation: str) -> dict[str, Any]:
    return {"weights": weight.tolist(), "bias": bias.tolist(), "activation": activation}


def _linear(linear: Any, activation: str) -> dict[str, Any]:
    return _layer(to_float64(linear.weight), to_float64(linear.bias), activation)


def _inputs(instance: Instance, target_speed: float) -> list[dict[str, Any]]:
    return [
        {"source": s, "offset": float(target_speed) if s == instance.speed else 0.0, "scale": 1.0}
        for s in instance.policy_inputs
    ]


def controller_block(
    model: Any, target_speed: float, instance: Instance = KINEMATIC
) -> dict[str, Any]:
    """The deterministic actor of an SB3 ``SAC`` model as the candidate's controller."""
    layers = [_layer(w, b, act) for w, b, act in actor_layers(model)]
    space = model.action_space
    return {
        "kind": "mlp",
        "inputs": _inputs(instance, target_speed),
        "layers": layers,
        "output": {
            "squash": "tanh",
            "low": [float(x) for x in np.asarray(space.low, dtype=np.float64)],
            "high": [float(x) for x in np.asarray(space.high, dtype=np.float64)],
        },
        "controls": list(CONTROLS),
    }


def sb3_actions_float64(
    model: Any,
    states: np.ndarray,
    target_speed: float,
    kappa: np.ndarray | None = None,
    instance: Instance = KINEMATIC,
) -> np.ndarray:
    """SB3's deterministic actor run in float64 on full states (and the curvature, for a
    policy that reads it) — the reference for tests —, then the env's clip."""
    x = np.atleast_2d(states).astype(np.float64)
    cols = [
        np.zeros(x.shape[0]) + (0.0 if kappa is None else np.ravel(kappa))
        if s == KAPPA
        else x[:, instance.states.index(s)]
        for s in instance.policy_inputs
    ]
    offsets = [target_speed if s == instance.speed else 0.0 for s in instance.policy_inputs]
    obs = np.stack(cols, axis=1) - np.array(offsets)
    low = model.action_space.low.astype(np.float64)
    high = model.action_space.high.astype(np.float64)
    return np.clip(deterministic_actions(model, obs), low, high)  # type: ignore[no-any-return]


def barrier_block(net: Any, dims: tuple[str, ...] = STATES) -> dict[str, Any]:
    """A :class:`~abfcert.learn.barrier.BarrierNet` over ``dims`` as the candidate's barrier
    block."""
    offset = to_float64(net.offset)
    scale = to_float64(net.scale)
    return {
        "inputs": [
            {"source": s, "offset": float(o), "scale": float(c)}
            for s, o, c in zip(dims, offset, scale, strict=True)
        ],
        "layers": [_linear(net.hidden, "tanh"), _linear(net.out, "identity")],
    }
