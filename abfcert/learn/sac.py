"""SAC as every policy trainer and exporter shares it (the kinematic learner and TORCS).

stable-baselines3's SAC with ReLU MLPs of ``net_arch`` for the actor and the critics, on the
CPU with one torch thread (multithreading was measured 15–50× slower on this machine).
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np


class SacSettings(Protocol):
    """The fields of a trainer's config that SAC takes."""

    @property
    def seed(self) -> int: ...
    @property
    def learning_rate(self) -> float: ...
    @property
    def buffer_size(self) -> int: ...
    @property
    def batch_size(self) -> int: ...
    @property
    def gamma(self) -> float: ...
    @property
    def learning_starts(self) -> int: ...
    @property
    def net_arch(self) -> tuple[int, ...]: ...


def make_sac(env: Any, cfg: SacSettings) -> Any:
    """A seeded SAC model on ``env`` (deterministic for a given seed and environment)."""
    import torch
    from stable_baselines3 import SAC

    torch.set_num_threads(1)
    return SAC(
        "MlpPolicy",
        env,
        seed=cfg.seed,
        learning_rate=cfg.learning_rate,
        buffer_size=cfg.buffer_size,
        batch_size=cfg.batch_size,
        gamma=cfg.gamma,
        learning_starts=cfg.learning_starts,
        policy_kwargs={"net_arch": list(cfg.net_arch), "activation_fn": torch.nn.ReLU},
        device="cpu",
        verbose=0,
    )


def actor_layers(model: Any) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """The deterministic actor of an SB3 ``SAC`` model as ``(W, b, activation)`` layers:
    ``latent_pi``'s Linear+ReLU pairs, then ``mu`` with identity. float32 weights are cast to
    float64 exactly (the certificate covers the serialized weights). The action is
    ``tanh`` of the output, unscaled to the action box (see :func:`deterministic_actions`)."""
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
            layers.append((to_float64(m.weight), to_float64(m.bias), "relu"))
        elif not isinstance(m, torch.nn.ReLU):
            raise ValueError(f"unsupported layer in latent_pi: {type(m).__name__}")
    layers.append((to_float64(actor.mu.weight), to_float64(actor.mu.bias), "identity"))
    return layers


def deterministic_actions(model: Any, obs: np.ndarray) -> np.ndarray:
    """SB3's deterministic action run in float64 on (already normalised) observations — the
    reference the exporters are tested against: ``Actor.forward``'s deterministic path
    (flatten, latent_pi, mu, tanh; SB3 itself casts to float32) and ``unscale_action``."""
    import copy

    import torch

    actor = copy.deepcopy(model.policy.actor).double()
    with torch.no_grad():
        t = torch.from_numpy(np.atleast_2d(obs).astype(np.float64))
        squashed = torch.tanh(actor.mu(actor.latent_pi(torch.flatten(t, 1)))).numpy()
    low = model.action_space.low.astype(np.float64)
    high = model.action_space.high.astype(np.float64)
    return low + (0.5 * (squashed + 1.0)) * (high - low)  # type: ignore[no-any-return]


def to_float64(t: Any) -> np.ndarray:
    """A torch tensor as a float64 numpy array (float32 → float64 is exact)."""
    return t.detach().cpu().double().numpy().copy()  # type: ignore[no-any-return]
