"""Stage 2: safe states from rollouts with randomised initial states (paper §IV-a), their
black-box transitions, and held-out safe rollouts from the initial set.

A rollout counts only if it never fails (unsafe or out of the full-state box): every state it
visits is then safe. States are taken every ``stride`` steps, thinned to an even cover of the
visited set in the barrier's (observed) dimensions, and ``N_s`` of them drawn at random; they
are *full* states (with the hidden ones, when the barrier reads only some states: the
recorded states of the paper's nearest-neighbour synthesis, §IV-c).
Each safe state gets one successor per extreme curvature (κ_min, κ_max, held over one env
step): f is monotone in κ, so the finite-difference Lie derivative's worst case over the κ
interval is one of the two.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abfcert.errors import InputError
from abfcert.learn.instance import Instance
from abfcert.learn.rollouts import Policy, one_step, rollout
from abfcert.learn.tracks import random_tracks


@dataclass(frozen=True)
class SafeConfig:
    n_safe: int = 10_000
    trajectories: int = 1000
    steps: int = 300
    stride: int = 2
    bins: int = 64
    per_bin: int = 5
    init_low: tuple[float, ...] = (-1.4, -0.3, 26.0)
    init_high: tuple[float, ...] = (1.4, 0.3, 34.0)
    holdout_trajectories: int = 200
    holdout_steps: int = 500
    holdout_stride: int = 10


def safe_states(
    rng: np.random.Generator,
    instance: Instance,
    policy: Policy,
    cfg: SafeConfig,
    skip: int = 0,
    starts: np.ndarray | None = None,
) -> tuple[np.ndarray, dict[str, float]]:
    """``N_s`` full states visited by non-failing rollouts from uniform initial states (the
    first ``skip`` steps of each rollout left out), and from ``starts`` too when given (rows
    after the uniform draws, which stay the same; the tracks of all are drawn after them)."""
    x0 = rng.uniform(cfg.init_low, cfg.init_high, size=(cfg.trajectories, instance.n_states))
    if starts is not None:
        x0 = np.concatenate([x0, starts])
    n = x0.shape[0]
    r = rollout(instance, policy, x0, cfg.steps, tracks=random_tracks(rng, n, instance.kappa))
    ok = ~r.failed
    pool = r.states[skip :: cfg.stride][:, ok].reshape(-1, instance.n_states)
    if pool.shape[0] == 0:
        raise InputError(
            f"every one of {n} safe-state rollouts failed: the policy does not keep the car on the road"
        )
    thin = thin_uniform(
        rng, pool, instance.lo, instance.hi, cfg.bins, cfg.per_bin, instance.obs_columns
    )
    # a weak policy (toy runs) may leave fewer than N_s states: then all of them are used
    pick = rng.choice(thin.shape[0], size=min(cfg.n_safe, thin.shape[0]), replace=False)
    stats = {
        "rollouts": float(n),
        "failed_rollouts": float((~ok).sum()),
        "pool": float(pool.shape[0]),
        "thinned_pool": float(thin.shape[0]),
    }
    return thin[pick], stats


def thin_uniform(
    rng: np.random.Generator,
    x: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    bins: int,
    per_bin: int,
    columns: tuple[int, ...] | None = None,
) -> np.ndarray:
    """At most ``per_bin`` random rows of ``x`` per cell of a ``bins``^d grid over the box
    ``[lo, hi]`` of the ``columns`` (default all; d their number): rollouts linger near the
    target, so their states are thinned to an even cover of the visited set (otherwise kNN
    labels its sparse outer layers unsafe)."""
    z = x if columns is None else x[:, list(columns)]
    k = np.clip(((z - lo) / (hi - lo) * bins).astype(np.int64), 0, bins - 1)
    key = np.ravel_multi_index(tuple(k.T), (bins,) * z.shape[1])
    order = rng.permutation(x.shape[0])
    key = key[order]
    srt = np.argsort(key, kind="stable")
    ks = key[srt]
    first = np.r_[0, np.nonzero(np.diff(ks))[0] + 1]
    rank = np.arange(ks.size) - np.repeat(first, np.diff(np.r_[first, ks.size]))
    return x[order[srt[rank < per_bin]]]


def successors(instance: Instance, policy: Policy, x: np.ndarray) -> np.ndarray:
    """One env step from each full state under κ_min and under κ_max: shape (N, 2, n)."""
    return np.stack([one_step(instance, policy, x, k) for k in instance.kappa], axis=1)


def holdout_states(
    rng: np.random.Generator, instance: Instance, policy: Policy, cfg: SafeConfig
) -> tuple[np.ndarray, float]:
    """Full states of rollouts started uniformly in the initial set (random tracks), every
    ``holdout_stride`` steps; returns them and the share of failed rollouts."""
    n = cfg.holdout_trajectories
    x0 = rng.uniform(instance.initial_lo, instance.initial_hi, size=(n, instance.n_states))
    r = rollout(
        instance, policy, x0, cfg.holdout_steps, tracks=random_tracks(rng, n, instance.kappa)
    )
    keep = r.alive[:: cfg.holdout_stride]
    return r.states[:: cfg.holdout_stride][keep], float(r.failed.mean())
