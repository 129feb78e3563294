"""Export a stable-baselines3 SAC actor to the policy JSON (:mod:`abfcert.torcs.policy`).

The deterministic SAC action is ``tanh(mu(latent_pi(obs)))`` unscaled to the action box; the
observation is the env's normalised signal vector. So the export is: the env's offsets and
scales as the input map, ``latent_pi``'s Linear+ReLU layers, ``mu`` with identity, tanh
squashing onto the action space's bounds. float32 weights are cast to float64 exactly.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from abfcert.learn.sac import actor_layers, deterministic_actions
from abfcert.torcs.observe import CONTROLS, OBSERVATION
from abfcert.torcs.policy import MlpPolicy


def export_actor(model: Any) -> MlpPolicy:
    """The deterministic actor of an SB3 ``SAC`` model as an :class:`MlpPolicy`."""
    weights, biases, acts = zip(*actor_layers(model), strict=True)
    space = model.action_space
    return MlpPolicy(
        sources=tuple(n for n, _, _ in OBSERVATION),
        offsets=np.array([o for _, o, _ in OBSERVATION]),
        scales=np.array([c for _, _, c in OBSERVATION]),
        weights=weights,
        biases=biases,
        activations=acts,
        low=np.asarray(space.low, dtype=np.float64),
        high=np.asarray(space.high, dtype=np.float64),
        controls=CONTROLS,
    )


def sb3_actions_float64(model: Any, signals: np.ndarray) -> np.ndarray:
    """SB3's deterministic actor run in float64 on raw signals (the reference for tests)."""
    offsets = np.array([o for _, o, _ in OBSERVATION])
    scales = np.array([c for _, _, c in OBSERVATION])
    return deterministic_actions(model, (np.atleast_2d(signals) - offsets) / scales)
