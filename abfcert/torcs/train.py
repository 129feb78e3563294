"""Train the TORCS driving policy: SAC (stable-baselines3), 2×128 ReLU actor, 20 m/s.

By default grid resets only (the paper's setting): episodes start at rest from grid
positions spread along the track; ``reset_mode="state"`` places the car at poses drawn from a
box instead (beyond the paper). Every ``eval_every`` steps the deterministic actor is exported and driven
for one lap from the 100 m grid position; the best lap (completed first, then lowest mean
``|d_e| + |θ_e|``) is kept, since SAC's learning curves are not monotonic. One thread.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from abfcert.torcs.evaluate import LapRun, drive_laps, policy_actor
from abfcert.torcs.policy import MlpPolicy, save
from abfcert.torcs.race import grid_starts


@dataclass(frozen=True)
class TrainConfig:
    track: str = "g-track-1"
    steps: int = 150_000
    seed: int = 0
    eval_every: int = 10_000
    grid_points: int = 16
    max_steps: int = 3000
    learning_starts: int = 5_000
    buffer_size: int = 300_000
    batch_size: int = 256
    learning_rate: float = 3e-4
    gamma: float = 0.99
    net_arch: tuple[int, ...] = (128, 128)
    # grid: episodes start at rest from grid positions (the paper's setting); state: placed
    # at a pose drawn from [pose_low, pose_high] over (d_e, θ_e, v_x, v_y, r) anywhere on the
    # track (beyond the paper), so that the policy learns to turn back from those errors
    reset_mode: str = "grid"
    pose_low: tuple[float, ...] = (-2.0, -0.2, 15.0, -0.5, -0.2)
    pose_high: tuple[float, ...] = (2.0, 0.2, 25.0, 0.5, 0.2)
    notes: dict[str, Any] = field(default_factory=dict)


RECOVERY_STARTS = TrainConfig(
    steps=100_000,
    reset_mode="state",
    max_steps=500,
    pose_low=(-2.0, -0.3, 17.0, -0.3, -0.2),
    pose_high=(2.0, 0.3, 23.0, 0.3, 0.2),
)
"""Episodes of 10 s from poses up to 2 m and 0.3 rad off the path, at 17–23 m/s, anywhere
on the track (state resets): the policy learns to turn back from where the barrier's
zero level lies, as the dynamic row's policy does from its wide starts."""


def _score(run: LapRun) -> tuple[int, float]:
    return (run.laps_completed, -(run.mean_abs_d_e + run.mean_abs_theta_e))


def train(
    cfg: TrainConfig,
    out: Path,
    *,
    say: Callable[[str], None] = print,
    log_path: Path | None = None,
) -> tuple[MlpPolicy, dict[str, Any]]:
    """Train, keep the best evaluated policy, write it to ``out``; returns it and a log
    (also written to ``log_path`` after every evaluation, so a crash leaves one)."""
    from stable_baselines3.common.callbacks import BaseCallback

    from abfcert.learn.sac import make_sac
    from abfcert.torcs.bridge import Session
    from abfcert.torcs.env import TorcsPathTrackingEnv
    from abfcert.torcs.export import export_actor
    from abfcert.torcs.race import Race

    with Session(Race(track=cfg.track)) as probe:
        length = float(probe.state[probe_index("track_length")])
    env = TorcsPathTrackingEnv(
        cfg.track,
        reset_mode=cfg.reset_mode,
        grid_starts=grid_starts(length, cfg.grid_points),
        max_steps=cfg.max_steps,
        pose_low=cfg.pose_low,
        pose_high=cfg.pose_high,
    )
    model = make_sac(env, cfg)
    history: list[dict[str, Any]] = []
    best: dict[str, Any] = {}
    t0 = time.monotonic()

    class Evaluate(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % cfg.eval_every == 0:
                policy = export_actor(self.model)
                run = drive_laps(policy_actor(policy), track=cfg.track, laps=1)
                entry = {"step": self.num_timesteps, "wall_s": time.monotonic() - t0, **asdict(run)}
                history.append(entry)
                if not best or _score(run) > _score(best["run"]):
                    best.update(run=run, policy=policy, step=self.num_timesteps)
                    save(policy, out)
                if log_path is not None:
                    write_log(_log(cfg, best, t0, history), log_path)
                say(
                    f"step {self.num_timesteps:>7}: lap {run.laps_completed}/1, "
                    f"mean |d_e| {run.mean_abs_d_e:.3f} m, |θ_e| {run.mean_abs_theta_e:.4f}, "
                    f"v {run.mean_speed:.2f} m/s, {run.ended}, {entry['wall_s']:.0f} s"
                )
            return True

    try:
        model.learn(total_timesteps=cfg.steps, callback=Evaluate())
    finally:
        env.close()
    if not best:
        policy = export_actor(model)
        save(policy, out)
        best.update(policy=policy, step=cfg.steps, run=None)
    log = _log(cfg, best, t0, history)
    if log_path is not None:
        write_log(log, log_path)
    return best["policy"], log


def _log(
    cfg: TrainConfig, best: dict[str, Any], t0: float, history: list[dict[str, Any]]
) -> dict[str, Any]:
    return {
        "config": {
            **asdict(cfg),
            "net_arch": list(cfg.net_arch),
            "pose_low": list(cfg.pose_low),
            "pose_high": list(cfg.pose_high),
        },
        "best_step": best.get("step"),
        "wall_seconds": time.monotonic() - t0,
        "cpu_seconds": time.process_time(),
        "history": history,
        "versions": _versions(),
    }


def probe_index(name: str) -> int:
    from abfcert.torcs.protocol import S

    return S[name]


def _versions() -> dict[str, str]:
    import gymnasium
    import stable_baselines3
    import torch

    from abfcert.torcs.setup import package_version

    return {
        "torch": torch.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "gymnasium": gymnasium.__version__,
        "numpy": np.__version__,
        "torcs": package_version("torcs") or "?",
    }


def write_log(log: dict[str, Any], path: Path) -> None:
    path.write_text(json.dumps(log, indent=1, allow_nan=False) + "\n")
