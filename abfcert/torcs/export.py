"""Export a stable-baselines3 SAC actor to the policy JSON (:mod:`abfcert.torcs.policy`).

The deterministic SAC action is ``tanh(mu(latent_pi(obs)))`` unscaled to the action box; the
observation is the env's normalised signal vector. So the export is: the env's offsets and
scales as the input map, ``latent_pi``'s Linear+ReLU layers, ``mu`` with identity, tanh
squashing onto the action space's bounds. float32 weights are cast to float64 exactly.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from abfcert.torcs.observe import CONTROLS, OBSERVATION
from abfcert.torcs.policy import MlpPolicy


def export_actor(model: Any) -> MlpPolicy:
    """The deterministic actor of an SB3 ``SAC`` model as an :class:`MlpPolicy`."""
    import torch

    actor = model.policy.actor
    if getattr(actor, "use_sde", False):
        raise ValueError("gSDE actors are not supported")
    weights, biases, acts = [], [], []
    modules = list(actor.latent_pi)
    for i, m in enumerate(modules):
        if isinstance(m, torch.nn.Linear):
            follower = modules[i + 1] if i + 1 < len(modules) else None
            if not isinstance(follower, torch.nn.ReLU):
                raise ValueError("latent_pi must alternate Linear and ReLU")
            weights.append(m.weight.detach().cpu().double().numpy().copy())
            biases.append(m.bias.detach().cpu().double().numpy().copy())
            acts.append("relu")
        elif not isinstance(m, torch.nn.ReLU):
            raise ValueError(f"unsupported layer in latent_pi: {type(m).__name__}")
    weights.append(actor.mu.weight.detach().cpu().double().numpy().copy())
    biases.append(actor.mu.bias.detach().cpu().double().numpy().copy())
    acts.append("identity")
    space = model.action_space
    return MlpPolicy(
        sources=tuple(n for n, _, _ in OBSERVATION),
        offsets=np.array([o for _, o, _ in OBSERVATION]),
        scales=np.array([c for _, _, c in OBSERVATION]),
        weights=tuple(weights),
        biases=tuple(biases),
        activations=tuple(acts),
        low=np.asarray(space.low, dtype=np.float64),
        high=np.asarray(space.high, dtype=np.float64),
        controls=CONTROLS,
    )


def sb3_actions_float64(model: Any, signals: np.ndarray) -> np.ndarray:
    """SB3's deterministic actor run in float64 on raw signals (the reference for tests)."""
    import copy

    import torch

    actor = copy.deepcopy(model.policy.actor).double()
    offsets = np.array([o for _, o, _ in OBSERVATION])
    scales = np.array([c for _, _, c in OBSERVATION])
    obs = torch.from_numpy((np.atleast_2d(signals) - offsets) / scales)
    with torch.no_grad():
        # Actor.forward's preprocessing casts to float32; this is its deterministic path
        # (flatten, latent_pi, mu, tanh) kept in float64.
        squashed = torch.tanh(actor.mu(actor.latent_pi(torch.flatten(obs, 1)))).numpy()
    low, high = (
        model.action_space.low.astype(np.float64),
        model.action_space.high.astype(np.float64),
    )
    return low + (squashed + 1.0) * (high - low) / 2.0
