"""PPO, plain or barrier-guided (paper §VI, Fig. 5b), on the instance's env.

stable-baselines3's PPO with 2×128 ReLU actor and critic on the env with actions rescaled to
[−1, 1]² (gymnasium's ``RescaleAction``: one Gaussian scale fits both controls). One *update*
is one PPO iteration: ``n_steps`` env steps collected, then ``n_epochs`` epochs of minibatch
SGD on them.

Guided (``guided=True``): after ``guide_after`` updates (K, the paper's 150) and every
``refresh_every`` updates after that (M), the current deterministic actor is exported, the
barrier pipeline (:func:`abfcert.learn.adversarial.run_barrier`) runs on it at the reduced
size ``barrier`` (a :class:`BarrierConfig` and grid), its best round is checked once by the
checker (interval mode, ``guide_depth`` refinement levels, near B = 0 only), and the boundary
cells of that check (uncertified first, certified ones near them; :mod:`abfcert.learn.resets`)
become the reset distribution, mixed into the episode starts with probability ``p_cells``.

Controller export: SB3's deterministic action is the Gaussian mean ``y``, clipped to [−1, 1]
and rescaled, ``u = c + s·clip(y, −1, 1)`` with ``c, s`` the actuator box's centre and half
width; as ``s > 0`` that is ``clip(c + s·y, low, high)``, so the block's last layer is ``mu``
with the affine map folded in (``W' = diag(s) W``, ``b' = s b + c``; float64) and no squash,
followed by the checker's actuator clip.

Evaluation: the exported controller's mean return (the env's reward) on a fixed set of
``eval_episodes`` initial states and random tracks drawn once from ``eval_seed``, by the
vectorised rollout of the env's loop.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from abfcert.learn.adversarial import BarrierConfig
from abfcert.learn.env import Reward
from abfcert.learn.instance import CONTROLS, KINEMATIC, Instance
from abfcert.learn.progress import bar, say
from abfcert.learn.resets import Cells


@dataclass(frozen=True)
class PPOConfig:
    seed: int = 1
    updates: int = 300
    n_steps: int = 1024
    n_epochs: int = 5
    batch_size: int = 128
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    log_std_init: float = -0.5
    net_arch: tuple[int, ...] = (128, 128)
    max_steps: int = 500
    init_low: tuple[float, ...] = (-1.5, -0.3, 25.0)
    init_high: tuple[float, ...] = (1.5, 0.3, 35.0)
    eval_every: int = 10  # updates
    eval_episodes: int = 32
    eval_steps: int = 500
    eval_seed: int = 12345
    # guidance
    guided: bool = False
    guide_after: int = 150  # K
    refresh_every: int = 50  # M
    p_cells: float = 0.3
    p_uncertified: float = 0.5
    radius: int = 2
    guide_depth: int = 0


@dataclass(frozen=True)
class Guidance:
    """The reduced barrier pipeline the guided arm runs (and the final figures use)."""

    barrier: BarrierConfig
    grid: tuple[int, ...]
    run_dir: Path = field(default_factory=lambda: Path("runs") / "ppo-guidance")


def make_env(cfg: PPOConfig, instance: Instance) -> tuple[Any, Any]:
    """The training env — the instance's env, :class:`CellResets` (no cells yet), actions
    rescaled to [−1, 1] — and its :class:`CellResets` layer."""
    import gymnasium as gym

    from abfcert.learn.env import make_env as base_env
    from abfcert.learn.resets import CellResets

    env = base_env(
        instance, init_low=cfg.init_low, init_high=cfg.init_high, max_steps=cfg.max_steps
    )
    resets = CellResets(
        env,
        None,
        p_cells=cfg.p_cells,
        p_uncertified=cfg.p_uncertified,
        fill_low=cfg.init_low,
        fill_high=cfg.init_high,
        seed=cfg.seed,
    )
    low = -np.ones(2, dtype=np.float32)
    return gym.wrappers.RescaleAction(resets, low, -low), resets


def make_ppo(env: Any, cfg: PPOConfig) -> Any:
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    arch = list(cfg.net_arch)
    return PPO(
        "MlpPolicy",
        env,
        seed=cfg.seed,
        n_steps=cfg.n_steps,
        n_epochs=cfg.n_epochs,
        batch_size=cfg.batch_size,
        learning_rate=cfg.learning_rate,
        gamma=cfg.gamma,
        gae_lambda=cfg.gae_lambda,
        policy_kwargs={
            "net_arch": {"pi": arch, "vf": arch},
            "activation_fn": torch.nn.ReLU,
            "log_std_init": cfg.log_std_init,
        },
        device="cpu",
        verbose=0,
    )


def controller_block(model: Any, instance: Instance = KINEMATIC) -> dict[str, Any]:
    """The deterministic PPO actor as the candidate's controller (see the module)."""
    import torch

    from abfcert.learn.export import _inputs, _layer
    from abfcert.learn.sac import to_float64

    layers = []
    mods = list(model.policy.mlp_extractor.policy_net)
    for i, m in enumerate(mods):
        if isinstance(m, torch.nn.Linear):
            if i + 1 >= len(mods) or not isinstance(mods[i + 1], torch.nn.ReLU):
                raise ValueError("policy_net must alternate Linear and ReLU")
            layers.append(_layer(to_float64(m.weight), to_float64(m.bias), "relu"))
    low, high = instance.action_low, instance.action_high
    c, s = 0.5 * (low + high), 0.5 * (high - low)
    w, b = to_float64(model.policy.action_net.weight), to_float64(model.policy.action_net.bias)
    layers.append(_layer(s[:, None] * w, s * b + c, "identity"))
    return {
        "kind": "mlp",
        "inputs": _inputs(instance, instance.target_speed),
        "layers": layers,
        "output": {"squash": "none"},
        "controls": list(CONTROLS),
    }


@dataclass(frozen=True)
class EvalSet:
    """Fixed initial states and tracks (drawn once; both arms and every seed see the same)."""

    x0: np.ndarray
    tracks: Any
    steps: int

    @staticmethod
    def draw(cfg: PPOConfig, instance: Instance) -> EvalSet:
        from abfcert.learn.tracks import random_tracks

        rng = np.random.default_rng(cfg.eval_seed)
        n = cfg.eval_episodes
        x0 = rng.uniform(cfg.init_low, cfg.init_high, size=(n, instance.n_states))
        return EvalSet(x0, random_tracks(rng, n, instance.kappa), cfg.eval_steps)


def episode_returns(
    block: dict[str, Any], instance: Instance, ev: EvalSet, reward: Reward | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Per episode of ``ev``, the env's return ``Σ r_t`` (the crash penalty on the step that
    terminates) and whether it crashed; the env's loop, vectorised."""
    from abfcert.learn.policy import controller
    from abfcert.learn.rollouts import rollout

    rw = reward or Reward()
    r = rollout(instance, controller(block, instance), ev.x0, ev.steps, tracks=ev.tracks)
    x = r.states[1:]  # (T, N, n): the state each step reaches
    v = x[..., instance.speed_column]
    span = instance.action_high - instance.action_low
    du = np.diff(r.actions, axis=0, prepend=r.actions[:1])  # the first step has no change
    cost = rw.w_d * np.abs(x[..., 0]) + rw.w_theta * np.abs(x[..., 1])
    cost += rw.w_v * np.abs(v - instance.target_speed)
    cost += rw.w_rate * (np.abs(du) / span).sum(axis=2)
    step_r = rw.alive - cost
    ran = r.alive[:-1]  # the step was taken by a running episode
    ended = ran & ~r.alive[1:]
    step_r = np.where(ended, step_r - rw.crash, step_r)
    return (step_r * ran).sum(axis=0), r.failed


def escape_rate(
    candidate: dict[str, Any], instance: Instance, n: int = 200, steps: int = 300, seed: int = 0
) -> float:
    """The share of ``n`` closed-loop rollouts (the env's loop, random tracks, ``steps``
    steps) from states drawn uniformly in {B ≥ 0} ∩ D (rejection) that reach B < 0 or crash
    — the barrier's escape rate under its own policy."""
    from abfcert.learn.policy import controller
    from abfcert.learn.quickcheck import barrier_screen
    from abfcert.learn.rollouts import rollout
    from abfcert.learn.tracks import random_tracks

    if instance.hidden:
        raise ValueError("escape_rate needs a barrier over every state")
    rng = np.random.default_rng(seed)
    bar_block = candidate["barrier"]
    cols = list(instance.obs_columns)
    x0 = np.empty((0, instance.n_states))
    for _ in range(100):
        x = rng.uniform(instance.lo, instance.hi, size=(20 * n, instance.lo.size))
        x0 = np.concatenate([x0, x[barrier_screen(bar_block, x)[0] >= 0]])
        if x0.shape[0] >= n:
            break
    if x0.shape[0] < n:
        raise RuntimeError("could not draw enough states in {B ≥ 0}")
    x0 = x0[:n]
    pol = controller(candidate["controller"], instance)
    r = rollout(instance, pol, x0, steps, tracks=random_tracks(rng, n, instance.kappa))
    b = barrier_screen(bar_block, r.states[:, :, cols].reshape(-1, len(cols)))[0]
    below = (b.reshape(steps + 1, n) < 0) & r.alive
    return float((below.any(axis=0) | r.failed).mean())


def guide(
    block: dict[str, Any], instance: Instance, g: Guidance, tag: str, depth: int, radius: int
) -> tuple[Cells, dict[str, Any], Any, bytes]:
    """The barrier pipeline on ``block`` at the reduced size, one check of its best round,
    and the reset cells from that check; returns the cells, a summary, the check and the
    candidate bytes."""
    from dataclasses import replace

    import abfcert
    from abfcert.api import build_settings
    from abfcert.learn.adversarial import run_barrier
    from abfcert.learn.resets import boundary_cells
    from abfcert.learn.runfolder import RunFolder

    t = time.perf_counter()
    inst = replace(instance, grid=g.grid)
    res = run_barrier(
        g.barrier,
        block,
        RunFolder(g.run_dir / tag),
        instance=inst,
        final_check=False,
        show_progress=False,
        name=f"{instance.name}-ppo-barrier",
    )
    if instance.hidden and g.barrier.sampled_constants:
        # the row's own mode: the interval check over the hidden box H proves almost nothing
        # there, so its "uncertified" would be the whole boundary and guide nowhere
        from abfcert.learn.quickcheck import sampled_check

        cert = sampled_check(res.data, g.barrier.workers)
    else:
        cert = abfcert.check(
            res.data,
            settings=build_settings(
                depth=depth, near_boundary_only=depth == 0, workers=g.barrier.workers
            ),
        )
    cells = boundary_cells(cert.result, instance.obs_columns, radius)
    p = cert.predicate
    summary = {
        "best_round": res.best_round,
        "boundary_cells": p.counts.boundary,
        "uncertified_cells": p.counts.uncertified,
        "epsilon": p.epsilon.verdict_value,
        "epsilon_cells": p.epsilon.cells,
        **cells.to_json(),
        "seconds": round(time.perf_counter() - t, 1),
    }
    return cells, summary, cert, res.data


def train_ppo(
    cfg: PPOConfig,
    instance: Instance = KINEMATIC,
    guidance: Guidance | None = None,
    *,
    show_progress: bool = True,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Train PPO for ``cfg.updates`` updates; returns the final controller block and the log
    (the evaluation curve, every guidance event, the reset counts)."""
    from stable_baselines3.common.callbacks import BaseCallback

    if cfg.guided and guidance is None:
        raise ValueError("guided PPO needs the reduced barrier pipeline (guidance)")
    env, resets = make_env(cfg, instance)
    model = make_ppo(env, cfg)
    ev = EvalSet.draw(cfg, instance)
    curve: list[dict[str, Any]] = []
    events: list[dict[str, Any]] = []
    t0 = time.monotonic()

    def evaluate(update: int) -> None:
        ret, failed = episode_returns(controller_block(model, instance), instance, ev)
        curve.append(
            {
                "update": update,
                "steps": update * cfg.n_steps,
                "mean_return": float(ret.mean()),
                "failed_share": float(failed.mean()),
                "wall_seconds": round(time.monotonic() - t0, 1),
            }
        )

    def refresh(update: int) -> None:
        assert guidance is not None
        block = controller_block(model, instance)
        cells, summary, _, _ = guide(
            block, instance, guidance, f"seed{cfg.seed}-u{update:04d}", cfg.guide_depth, cfg.radius
        )
        resets.set_cells(cells)
        events.append({"update": update, **summary})
        say(
            f"update {update}: barrier refreshed, {summary['uncertified']} uncertified + "
            f"{summary['certified_near']} certified cells as resets ({summary['seconds']:.0f} s)"
        )

    with bar(f"PPO{' guided' if cfg.guided else ''}", cfg.updates, enabled=show_progress) as b:

        class Hooks(BaseCallback):  # type: ignore[misc]
            def _on_rollout_start(self) -> None:
                u = self.model.num_timesteps // cfg.n_steps  # updates completed
                if u:
                    b.advance()
                if u % cfg.eval_every == 0:
                    evaluate(u)
                    b.update(info=f"update {u}: mean return {curve[-1]['mean_return']:.1f}")
                k = u - cfg.guide_after
                if cfg.guided and k >= 0 and k % cfg.refresh_every == 0:
                    refresh(u)

            def _on_step(self) -> bool:
                return True

        model.learn(total_timesteps=cfg.updates * cfg.n_steps, callback=Hooks())
        b.advance()
    if not curve or curve[-1]["update"] != cfg.updates:
        evaluate(cfg.updates)
    block = controller_block(model, instance)
    log = {
        "algo": "ppo",
        "config": {**asdict(cfg), "net_arch": list(cfg.net_arch)},
        "guidance": None
        if guidance is None or not cfg.guided
        else {"barrier": guidance.barrier.to_json(), "grid": list(guidance.grid)},
        "reward": asdict(Reward()),
        "curve": curve,
        "guidance_events": events,
        "starts": dict(resets.starts),
        "final_metrics": curve[-1],
        "wall_seconds": round(time.monotonic() - t0, 1),
    }
    return block, log


__all__ = ["EvalSet", "Guidance", "PPOConfig", "controller_block", "episode_returns", "train_ppo"]
