"""Configurations: ``full`` is the issue's instance at the paper's sizes (N_s = N_u = 10,000,
742,500 cells); ``toy`` is the same pipeline at sizes that run in seconds (tests, smoke runs)."""

from __future__ import annotations

from dataclasses import dataclass

from abfcert.learn.adversarial import BarrierConfig
from abfcert.learn.instance import KINEMATIC, Instance
from abfcert.learn.policy import PolicyConfig
from abfcert.learn.sampling import SafeConfig


@dataclass(frozen=True)
class Preset:
    instance: Instance
    policy: PolicyConfig
    barrier: BarrierConfig


def full(seed: int = 0, workers: int = 2) -> Preset:
    return Preset(KINEMATIC, PolicyConfig(seed=seed), BarrierConfig(seed=seed, workers=workers))


def toy(seed: int = 0, workers: int = 1) -> Preset:
    return Preset(
        Instance(grid=(30, 30, 8)),
        PolicyConfig(
            steps=1000,
            seed=seed,
            eval_every=500,
            learning_starts=200,
            eval_episodes=8,
            eval_steps=100,
            batch_size=64,
        ),
        BarrierConfig(
            seed=seed,
            safe=SafeConfig(
                n_safe=600, trajectories=60, steps=200, holdout_trajectories=20, holdout_steps=200
            ),
            n_unsafe=600,
            knn_m=400,
            anchors=200,
            hidden=64,
            first_steps=300,
            round_steps=60,
            batch=512,
            max_rounds=2,
            patience=1,
            workers=workers,
            final_depth=1,
            speed_check=False,
        ),
    )
