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


def _f64(t: Any) -> np.ndarray:
    return t.detach().cpu().double().numpy().copy()  # type: ignore[no-any-return]


def _layer(linear: Any, activation: str) -> dict[str, Any]:
    return {
        "weights": _f64(linear.weight).tolist(),
        "bias": _f64(linear.bias).tolist(),
        "activation": activation,
    }


def controller_block(model: Any, target_speed: float) -> dict[str, Any]:
    """The deterministic actor of an SB3 ``SAC`` model as the candidate's controller."""
    import torch

    actor = model.policy.actor
    if getattr(actor, "use_sde", False):
        raise ValueError("gSDE actors are not supported")
    mods = list(actor.latent_pi)
    layers = []
    for i, m in enumerate(mods):
        if isinstance(m, torch.nn.Linear):
            if i + 1 >= len(mods) or not isinstance(mods[i + 1], torch.nn.ReLU):
                raise ValueError("latent_pi must alternate Linear and ReLU")
            layers.append(_layer(m, "relu"))
        elif not isinstance(m, torch.nn.ReLU):
            raise ValueError(f"unsupported layer in latent_pi: {type(m).__name__}")
    layers.append(_layer(actor.mu, "identity"))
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
    """SB3's deterministic actor run in float64 on states (the reference for tests):
    ``Actor.forward``'s deterministic path (flatten, latent_pi, mu, tanh) then SB3's
    ``unscale_action`` and the env's clip."""
    import copy

    import torch

    actor = copy.deepcopy(model.policy.actor).double()
    obs = np.atleast_2d(states).astype(np.float64) - np.array([0.0, 0.0, target_speed])
    with torch.no_grad():
        t = torch.from_numpy(obs)
        squashed = torch.tanh(actor.mu(actor.latent_pi(torch.flatten(t, 1)))).numpy()
    low = model.action_space.low.astype(np.float64)
    high = model.action_space.high.astype(np.float64)
    return np.clip(low + (0.5 * (squashed + 1.0)) * (high - low), low, high)  # type: ignore[no-any-return]


def barrier_block(net: Any) -> dict[str, Any]:
    """A :class:`~abfcert.learn.barrier.BarrierNet` as the candidate's barrier block."""
    offset = net.offset.detach().cpu().double().numpy()
    scale = net.scale.detach().cpu().double().numpy()
    return {
        "inputs": [
            {"source": s, "offset": float(o), "scale": float(c)}
            for s, o, c in zip(STATES, offset, scale, strict=True)
        ],
        "layers": [_layer(net.hidden, "tanh"), _layer(net.out, "identity")],
    }
