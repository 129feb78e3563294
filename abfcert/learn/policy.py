"""Stage 1: the SAC policy (stable-baselines3, 2×128 ReLU actor) on the instance's env.

Every ``eval_every`` steps the deterministic actor is exported to the candidate's controller
block and evaluated on a fixed set of vectorised rollouts (same loop as the env); the best
one is kept (SAC's learning curves are not monotonic): no failure first, then the lowest
tracking cost. One torch thread (measured: two threads on a shared machine are ~25× slower).
"""

from __future__ import annotations

import contextlib
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from abfcert.errors import InputError
from abfcert.learn.controller import AnalyticLaw, Controller
from abfcert.learn.instance import CONTROLS, KINEMATIC, Instance
from abfcert.learn.progress import bar, say
from abfcert.learn.rollouts import rollout
from abfcert.learn.tracks import random_tracks

if TYPE_CHECKING:
    from abfcert.learn.mpc import MPC

POLICY_FORMAT = "abfcert/learn/policy/v1"
SPEED_CAP_SHARE = 0.95  # of the speed-cap planes where a must point back into the domain


@dataclass(frozen=True)
class PolicyConfig:
    steps: int = 50_000
    seed: int = 1
    eval_every: int = 5_000
    eval_episodes: int = 64
    eval_steps: int = 600
    learning_starts: int = 2_000
    buffer_size: int = 200_000
    batch_size: int = 256
    learning_rate: float = 3e-4
    gamma: float = 0.995
    net_arch: tuple[int, ...] = (128, 128)
    max_steps: int = 500
    init_low: tuple[float, ...] = (-1.5, -0.3, 25.0)
    init_high: tuple[float, ...] = (1.5, 0.3, 35.0)


def controller(
    block: dict[str, Any], instance: Instance = KINEMATIC
) -> Controller | AnalyticLaw | MPC:
    """The policy of a controller block: an MLP, an analytic law (e.g. Stanley), or an
    external controller this package can run (``mpc``, rebuilt from its parameters)."""
    if block.get("kind") == "external":
        return external_controller(block, instance)
    if block.get("kind") == "analytic":
        return AnalyticLaw.from_block(
            block, instance.action_low, instance.action_high, CONTROLS, instance.variables
        )
    return Controller.from_block(
        block, instance.action_low, instance.action_high, CONTROLS, instance.variables
    )


def external_controller(block: dict[str, Any], instance: Instance) -> MPC:
    """The external controllers abfcert can run itself: ``mpc`` (:mod:`abfcert.learn.mpc`)."""
    from abfcert.learn.mpc import MPC, config_from_parameters

    if block.get("name") != "mpc":
        raise InputError(
            f"the external controller {block.get('name')!r} is not one abfcert can run (known: mpc)",
            field="controller.name",
        )
    try:
        cfg = config_from_parameters(dict(block.get("parameters", {})))
    except ValueError as exc:
        raise InputError(str(exc), field="controller.parameters") from None
    return MPC(instance, cfg)


def evaluate(
    block: dict[str, Any], instance: Instance, cfg: PolicyConfig, seed: int = 12345
) -> dict[str, float]:
    """Tracking quality on a fixed set of rollouts from the training distribution."""
    rng = np.random.default_rng(seed)
    n = cfg.eval_episodes
    x0 = rng.uniform(cfg.init_low, cfg.init_high, size=(n, instance.n_states))
    r = rollout(
        instance,
        controller(block, instance),
        x0,
        cfg.eval_steps,
        tracks=random_tracks(rng, n, instance.kappa),
    )
    late = r.states[cfg.eval_steps // 2 :]
    rate = np.abs(np.diff(r.actions, axis=0)).mean(axis=(0, 1))
    caps = speed_cap_signs(block, instance)
    out = {
        "failed_share": float(r.failed.mean()),
        "mean_abs_d_e": float(np.abs(late[..., 0]).mean()),
        "mean_abs_theta_e": float(np.abs(late[..., 1]).mean()),
        "mean_abs_dv": float(
            np.abs(late[..., instance.speed_column] - instance.target_speed).mean()
        ),
        "mean_abs_da": float(rate[0]),
        "mean_abs_ddelta": float(rate[1]),
        "max_abs_d_e": float(np.abs(r.states[..., 0]).max()),
        **caps,
    }
    for h in instance.hidden:  # the hidden states' spread (what the hidden box must hold)
        if h != instance.speed:
            col = r.states[..., instance.states.index(h)][r.alive]
            out[f"max_abs_{h}"] = float(np.abs(col).max())
    if instance.hidden:
        out["max_abs_delta"] = float(np.abs(r.actions[..., 1]).max())
    return out


def score(m: dict[str, float]) -> tuple[float, bool, float]:
    """Higher is better: fewer failures, then acceleration pointing back into the domain on
    (≥ 95 % of) both speed-cap planes, then low tracking cost."""
    cost = m["mean_abs_d_e"] + m["mean_abs_theta_e"] + 0.1 * m["mean_abs_dv"] + m["mean_abs_ddelta"]
    caps = min(m["accel_positive_at_v_min"], m["accel_negative_at_v_max"]) >= SPEED_CAP_SHARE
    return (-m["failed_share"], caps, -cost)


def speed_cap_signs(
    block: dict[str, Any],
    instance: Instance = KINEMATIC,
    d_range: tuple[float, float] = (-1.6, 1.6),
    theta_range: tuple[float, float] = (-0.35, 0.35),
    n: int = 101,
) -> dict[str, float]:
    """Shares of a grid on the speed-cap planes v = v_min and v = v_max of the full-state box
    where the learned acceleration points back into it (a > 0 at v_min, a < 0 at v_max), over
    the (d_e, θ_e) footprint of the safe rollouts' initial states (where the barrier's speed
    caps lie; other states and κ at 0): without it no barrier (and no hidden box over the
    speed) can close in v."""
    d, th = np.meshgrid(np.linspace(*d_range, n), np.linspace(*theta_range, n), indexing="ij")
    pts = np.zeros((d.size, instance.n_states))
    pts[:, 0], pts[:, 1] = d.ravel(), th.ravel()
    c = controller(block, instance)
    lo, hi = pts.copy(), pts.copy()
    v = instance.speed_column
    lo[:, v], hi[:, v] = instance.state_lo[v], instance.state_hi[v]
    k = np.zeros(d.size)
    a_lo, a_hi = c(lo, k)[:, 0], c(hi, k)[:, 0]
    return {
        "accel_positive_at_v_min": float(np.mean(a_lo > 0)),
        "accel_negative_at_v_max": float(np.mean(a_hi < 0)),
        "accel_min_at_v_min": float(a_lo.min()),
        "accel_max_at_v_max": float(a_hi.max()),
    }


def train_policy(
    cfg: PolicyConfig,
    instance: Instance = KINEMATIC,
    *,
    show_progress: bool = True,
    checkpoints: Path | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Train SAC; returns the best evaluated controller block and the training log. With
    ``checkpoints`` (a folder), every evaluated controller block is kept there."""
    from stable_baselines3.common.callbacks import BaseCallback

    from abfcert.learn.env import ENV_IDS, make_env
    from abfcert.learn.export import controller_block
    from abfcert.learn.sac import make_sac

    env = make_env(
        instance, init_low=cfg.init_low, init_high=cfg.init_high, max_steps=cfg.max_steps
    )
    model = make_sac(env, cfg)
    history: list[dict[str, Any]] = []
    best: dict[str, Any] = {}
    t0 = time.monotonic()

    with bar("SAC policy", cfg.steps, enabled=show_progress) as b:

        class Evaluate(BaseCallback):  # type: ignore[misc]
            def _on_step(self) -> bool:
                b.advance()
                if self.num_timesteps % cfg.eval_every == 0:
                    block = controller_block(self.model, instance.target_speed, instance)
                    m = evaluate(block, instance, cfg)
                    entry = {
                        "step": self.num_timesteps,
                        "wall_seconds": round(time.monotonic() - t0, 1),
                        **m,
                    }
                    history.append(entry)
                    if checkpoints is not None:
                        checkpoints.mkdir(parents=True, exist_ok=True)
                        (checkpoints / f"step_{self.num_timesteps:07d}.json").write_text(
                            json.dumps({"controller": block, "metrics": entry}) + "\n"
                        )
                    if not best or score(m) > score(best["metrics"]):
                        best.update(block=block, metrics=m, step=self.num_timesteps)
                    msg = (
                        f"step {self.num_timesteps}: |d_e| {m['mean_abs_d_e']:.3f} m, "
                        f"|{instance.speed} − {instance.target_speed:g}| {m['mean_abs_dv']:.2f} m/s, "
                        f"failed {m['failed_share']:.0%}, speed caps "
                        f"{m['accel_positive_at_v_min']:.0%}/{m['accel_negative_at_v_max']:.0%}, "
                        f"best @ {best['step']} ({entry['wall_seconds']:.0f} s)"
                    )
                    b.update(info=msg)
                    if show_progress:
                        say(msg)
                return True

        model.learn(total_timesteps=cfg.steps, callback=Evaluate())
    if not best:
        block = controller_block(model, instance.target_speed, instance)
        best.update(block=block, metrics=evaluate(block, instance, cfg), step=cfg.steps)
    log = {
        "config": {**asdict(cfg), "net_arch": list(cfg.net_arch)},
        "reward": asdict(env.reward),
        "env": {
            "id": ENV_IDS[instance.name],
            "dt": instance.dt,
            "max_steps": cfg.max_steps,
        },
        "best_step": best["step"],
        "best_metrics": best["metrics"],
        "wall_seconds": round(time.monotonic() - t0, 1),
        "history": history,
    }
    return best["block"], log


def save_policy(path: Path, block: dict[str, Any], log: dict[str, Any], command: str) -> None:
    doc = {
        "format": POLICY_FORMAT,
        "controller": block,
        "training": log,
        "command": command,
        "versions": versions(),
    }
    Path(path).write_text(json.dumps(doc, allow_nan=False) + "\n")


def load_policy(path: Path) -> dict[str, Any]:
    """The controller block of a policy file (ours, or a candidate's controller): an MLP, an
    analytic law with one law per control (e.g. ``abfcert.learn.stanley.stanley_block``), or
    an external controller abfcert can run (``abfcert.learn.mpc.mpc_block``)."""
    from pydantic import BaseModel

    from abfcert.schema import parse_json, read_bytes
    from abfcert.schema.candidate import AnalyticController, ExternalController, MLPController

    doc = parse_json(read_bytes(path, what="policy"), what="policy")
    block = doc.get("controller", doc) if isinstance(doc, dict) else doc
    kind = block.get("kind") if isinstance(block, dict) else None
    analytic = kind == "analytic"
    models: dict[str, type[BaseModel]] = {
        "analytic": AnalyticController,
        "external": ExternalController,
    }
    model = models.get(str(kind), MLPController)
    try:
        model.model_validate(block)
    except Exception as exc:
        raise InputError(
            f"{path}: not an {kind if kind in ('analytic', 'external') else 'MLP'} controller "
            f"block ({' '.join(str(exc).split())[:300]})"
        ) from None
    # an external controller's name is checked where it is built (external_controller)
    if analytic:
        if sorted(block["laws"]) != sorted(CONTROLS):
            raise InputError(f"{path}: the analytic controller needs laws for {list(CONTROLS)}")
    elif block.get("controls") != list(CONTROLS):
        raise InputError(f"{path}: controller controls must be {list(CONTROLS)}")
    return block  # type: ignore[no-any-return]


def versions() -> dict[str, str]:
    import importlib.metadata as md

    out = {}
    for name in (
        "abfcert",
        "torch",
        "stable-baselines3",
        "gymnasium",
        "numpy",
        "scikit-learn",
        "scipy",
    ):
        with contextlib.suppress(md.PackageNotFoundError):
            out[name] = md.version(name)
    return out
