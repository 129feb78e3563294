"""``abfcert train``: the learner's commands (the ``learn`` extra).

* ``abfcert train --system kinematic|dynamic|dynamic5 -o candidate.json`` — everything: policy, data,
  barrier, adversarial rounds, final check (``--policy P`` reuses a trained policy);
* ``abfcert train policy --system S -o policy.json`` — stage 1 (SAC);
* ``abfcert train barrier --system S --policy P -o candidate.json`` — stages 2–5.

Seeds make runs repeatable; run folders (``--run-dir``, default ``runs/<system>-<seed>``)
keep every round's candidate and a JSON lines log, and ``--resume`` continues one.
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import json  # noqa: E402
import shlex  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import click  # noqa: E402

from abfcert.errors import InputError  # noqa: E402

SYSTEMS = ("kinematic", "dynamic", "dynamic5")


def _command() -> str:
    """The invoked command, rebuilt from click's context (so it is right under any runner)."""
    ctx = click.get_current_context()
    words = ["abfcert", *ctx.command_path.split()[1:]]
    for k, v in ctx.params.items():
        if v is None or v is False or v == ():
            continue
        flag = "--" + k.replace("_", "-").replace("policy-path", "policy")
        flag = flag.replace("--overrides", "--set")
        if isinstance(v, tuple):
            for item in v:
                words += [flag, shlex.quote(str(item))]
            continue
        words += [flag] if v is True else [flag, shlex.quote(str(v))]
    return " ".join(words)


def _need_extra() -> None:
    import importlib.util

    missing = [
        m
        for m in ("torch", "gymnasium", "stable_baselines3", "sklearn")
        if importlib.util.find_spec(m) is None
    ]
    if missing:
        raise InputError(
            f"`abfcert train` needs the learn extra (missing: {', '.join(missing)}): pip install 'abfcert[learn]'"
        )


def _system(system: str | None) -> str:
    _need_extra()
    if system not in SYSTEMS:
        raise InputError(
            f"--system must be one of {', '.join(SYSTEMS)} (TORCS has its own pipeline: abfcert torcs)"
        )
    return system


def _preset(toy: bool, seed: int, workers: int, system: str = "kinematic") -> Any:
    from abfcert.learn import presets

    if toy:
        return presets.toy(seed, workers, system)
    return presets.full(seed, workers, system)


def _policy_stage(
    out: Path, steps: int | None, seed: int, toy: bool = False, system: str = "kinematic"
) -> dict[str, Any]:
    from abfcert.learn.policy import save_policy, train_policy
    from abfcert.learn.progress import say

    pre = _preset(toy, seed, 1, system)
    cfg = pre.policy if steps is None else replace(pre.policy, steps=steps)
    block, log = train_policy(cfg, pre.instance)
    save_policy(out, block, log, _command())
    m = log["best_metrics"]
    inst = pre.instance
    say(
        f"policy: {out} (best at step {log['best_step']}: mean |d_e| {m['mean_abs_d_e']:.3f} m, "
        f"|θ_e| {m['mean_abs_theta_e']:.4f} rad, |{inst.speed} − {inst.target_speed:g}| {m['mean_abs_dv']:.3f} m/s, "
        f"failed {m['failed_share']:.1%}; {log['wall_seconds']:.0f} s)"
    )
    return block


def _deployable(block: dict[str, Any], precision: str | None) -> None:
    """Refuse, before any work, a policy that cannot execute in ``precision`` (the candidate
    schema's own rule: a float32 network's weights, biases and output bounds are binary32)."""
    if precision is None:
        return
    if block.get("kind") != "mlp":
        raise InputError("--precision applies to network (mlp) policies only")
    from abfcert.schema import validate
    from abfcert.schema.candidate import MLPController

    try:
        validate(MLPController, {**block, "precision": precision}, what="policy")
    except InputError as exc:
        raise InputError(f"--precision {precision}: {exc}") from None


def _barrier_stage(
    block: dict[str, Any],
    out: Path,
    seed: int,
    run_dir: Path | None,
    resume: bool,
    rounds: int | None,
    workers: int,
    final: bool,
    toy: bool = False,
    speed_check: bool = True,
    system: str = "kinematic",
    hold: float | None = None,
    precision: str | None = None,
    overrides: tuple[str, ...] = (),
) -> None:
    from abfcert.learn.adversarial import run_barrier
    from abfcert.learn.overrides import apply_overrides
    from abfcert.learn.progress import say
    from abfcert.learn.runfolder import RunFolder

    pre = _preset(toy, seed, workers, system)
    cfg = pre.barrier
    if rounds is not None:
        cfg = replace(cfg, max_rounds=rounds)
    if not speed_check:
        cfg = replace(cfg, speed_check=False)
    if hold is not None or precision is not None:
        _deployable(block, precision)
        cfg = replace(cfg, hold_dt=hold, precision=precision)
    cfg = apply_overrides(cfg, overrides)
    source = None
    if block.get("kind") == "external":  # nothing to bound: the sampled mode throughout
        from abfcert.learn import presets
        from abfcert.learn.external import ControllerSource

        if system == "dynamic5":
            raise InputError(
                "an external controller needs a barrier over observed states (kinematic, dynamic)"
            )
        constants = cfg.sampled_constants or presets.KINEMATIC_SAMPLED
        cfg = replace(cfg, loop_check="sampled", sampled_constants=constants)
        source = ControllerSource(cfg, pre.instance, block)
    label = {"analytic": "stanley", "external": str(block.get("name"))}.get(
        str(block.get("kind")), "sac"
    )
    run = RunFolder(run_dir or Path("runs") / f"{system}-{seed}")
    t = time.perf_counter()
    res = run_barrier(
        cfg,
        block,
        run,
        instance=pre.instance,
        resume=resume,
        final_check=final,
        command=_command(),
        name=f"{system}-{label}-barrier",
        source=source,
    )
    out.write_bytes(res.data)
    total = time.perf_counter() - t
    stages = ", ".join(f"{k} {v:.0f} s" for k, v in res.stage_seconds.items())
    say(
        f"candidate: {out} (round {res.best_round} of {len(res.rounds) - 1}; run folder {run.path}; {total:.0f} s: {stages})"
    )
    if res.final is not None:
        p = res.final.predicate
        per = ", ".join(
            f"{c.dim} {100 * (1 - c.epsilon):.2f} %"
            for c in p.epsilon.per_class
            if c.epsilon is not None
        )
        eps = p.epsilon.cells
        say(
            f"final check: {p.verdict.evidence} {p.verdict.klass}; "
            f"certified {100 * (1 - (eps or 0)):.2f} % of boundary cells ({per})"
        )
        if p.hidden.applies:
            h = p.hidden
            near = next(e for e in res.rounds if e["round"] == res.best_round)
            share = near.get("hidden_outside_share")
            say(
                f"hidden box H over {', '.join(h.dims)}: invariance {'proved' if h.proved else 'not proved'} "
                f"({h.failed} of {h.faces_checked} face cells failed); recorded states near B = 0 outside H: "
                f"{'n/a' if share is None else f'{100 * share:.2f} %'} "
                f"(of {near.get('recorded_near_zero_level')}), of all recorded states: "
                f"{'n/a' if h.recorded_outside_share is None else f'{100 * h.recorded_outside_share:.2f} %'}"
            )
    if res.final_sampled is not None:
        s = res.final_sampled.predicate
        sv = s.epsilon.verdict_value
        say(
            f"sampled-mode estimate (the paper's): {s.verdict.evidence} {s.verdict.klass}; "
            f"certified {'n/a' if sv is None else f'{100 * (1 - sv):.2f} %'} (worst class)"
        )


@click.group(invoke_without_command=True)
@click.option(
    "--system",
    type=click.Choice(SYSTEMS),
    default=None,
    help="the closed loop to learn (only with no subcommand)",
)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False),
    default=None,
    help="candidate path (only with no subcommand)",
)
@click.option(
    "--policy",
    "policy_path",
    type=click.Path(dir_okay=False, exists=True),
    default=None,
    help="reuse a trained policy instead of training one",
)
@click.option("--seed", type=int, default=0, show_default=True, help="barrier seed")
@click.option(
    "--policy-seed",
    type=int,
    default=None,
    help="SAC seed [default: the shipped policy's: kinematic 1, dynamic 5]",
)
@click.option(
    "--policy-steps",
    type=click.IntRange(1000, None),
    default=None,
    help="SAC steps [default: 50000]",
)
@click.option("--run-dir", type=click.Path(file_okay=False), default=None)
@click.option("--workers", type=click.IntRange(1, 64), default=2, show_default=True)
@click.option("--toy", is_flag=True, hidden=True, help="toy sizes (tests, smoke runs)")
@click.pass_context
def train(
    ctx: click.Context,
    system: str | None,
    output: str | None,
    policy_path: str | None,
    seed: int,
    policy_seed: int | None,
    policy_steps: int | None,
    run_dir: str | None,
    workers: int,
    toy: bool,
) -> None:
    """Train policies and barrier candidates (the paper's pipeline). With no subcommand:
    everything, ending with a candidate ready for `abfcert check`."""
    if ctx.invoked_subcommand is not None:
        return
    if output is None:
        raise InputError("-o/--output is required")
    from abfcert.learn.policy import load_policy

    sysname = _system(system)
    if policy_path:
        block = load_policy(Path(policy_path))
    else:
        pol = Path(output).with_suffix(".policy.json")
        from abfcert.learn.presets import POLICY_SEED

        sac_seed = POLICY_SEED[sysname] if policy_seed is None else policy_seed
        block = _policy_stage(pol, policy_steps, sac_seed, toy, sysname)
    _barrier_stage(
        block,
        Path(output),
        seed,
        Path(run_dir) if run_dir else None,
        False,
        None,
        workers,
        True,
        toy,
        system=sysname,
    )


@train.command("policy")
@click.option("--system", type=click.Choice(SYSTEMS), required=True)
@click.option("-o", "--output", type=click.Path(dir_okay=False), required=True)
@click.option(
    "--algo", type=click.Choice(("sac", "ppo")), default="sac", show_default=True, help="trainer"
)
@click.option(
    "--steps", type=click.IntRange(1000, None), default=None, help="SAC steps [default: 50000]"
)
@click.option(
    "--guided",
    is_flag=True,
    help="PPO only: start episodes from the barrier's boundary cells (uncertified first)",
)
@click.option(
    "--updates", type=click.IntRange(1, None), default=None, help="PPO updates [default: 300]"
)
@click.option(
    "--guide-after",
    type=click.IntRange(0, None),
    default=150,
    show_default=True,
    help="PPO: updates before the first barrier (K)",
)
@click.option(
    "--refresh-every",
    type=click.IntRange(1, None),
    default=50,
    show_default=True,
    help="PPO: updates between barrier refreshes (M)",
)
@click.option(
    "--p-cells",
    type=click.FloatRange(0.0, 1.0),
    default=0.3,
    show_default=True,
    help="PPO: probability an episode starts in the boundary cells",
)
@click.option("--run-dir", type=click.Path(file_okay=False), default=None)
@click.option("--seed", type=int, default=1, show_default=True)
@click.option("--toy", is_flag=True, hidden=True, help="toy sizes (tests, smoke runs)")
def train_policy_cmd(
    system: str,
    output: str,
    algo: str,
    steps: int | None,
    guided: bool,
    updates: int | None,
    guide_after: int,
    refresh_every: int,
    p_cells: float,
    run_dir: str | None,
    seed: int,
    toy: bool,
) -> None:
    """Stage 1: SAC (2×128 ReLU actor), or PPO (2×128 ReLU actor; --guided: barrier-guided
    resets, paper Fig. 5b); writes the controller block and its training log."""
    sysname = _system(system)
    if algo == "sac":
        if guided or updates is not None:
            raise InputError("--guided and --updates need --algo ppo")
        _policy_stage(Path(output), steps, seed, toy, sysname)
        return
    if steps is not None:
        raise InputError("--steps is SAC's; PPO counts --updates")
    if sysname not in ("kinematic", "dynamic"):
        raise InputError("--algo ppo supports --system kinematic and dynamic")
    _ppo_stage(
        Path(output), seed, toy, guided, updates, guide_after, refresh_every, p_cells, run_dir,
        sysname,
    )  # fmt: skip


def _ppo_stage(
    out: Path,
    seed: int,
    toy: bool,
    guided: bool,
    updates: int | None,
    guide_after: int,
    refresh_every: int,
    p_cells: float,
    run_dir: str | None,
    system: str = "kinematic",
) -> None:
    from abfcert.learn import presets
    from abfcert.learn.policy import save_policy
    from abfcert.learn.ppo import PPOConfig, train_ppo
    from abfcert.learn.progress import say

    pre = presets.full(seed, 1, system)  # the system's instance and its policy's start box
    cfg = PPOConfig(
        seed=seed,
        guided=guided,
        guide_after=guide_after,
        refresh_every=refresh_every,
        p_cells=p_cells,
        init_low=pre.policy.init_low,
        init_high=pre.policy.init_high,
    )
    if toy:  # toy sizes: a few short updates, a small evaluation set
        cfg = replace(
            cfg,
            updates=4,
            n_steps=64,
            batch_size=32,
            n_epochs=2,
            eval_every=2,
            eval_episodes=4,
            eval_steps=50,
        )
    if updates is not None:
        cfg = replace(cfg, updates=updates)
    g = presets.ppo_guidance(seed, 1, run_dir or f"runs/ppo-{system}-{seed}", system)
    block, log = train_ppo(cfg, pre.instance, g if guided else None)
    save_policy(out, block, log, _command())
    m = log["final_metrics"]
    say(
        f"policy: {out} (PPO{' guided' if guided else ''}, {cfg.updates} updates of {cfg.n_steps} steps: "
        f"mean return {m['mean_return']:.1f} on the evaluation set, failed {m['failed_share']:.0%}; "
        f"{len(log['guidance_events'])} barrier refreshes; {log['wall_seconds']:.0f} s)"
    )


@train.command("stanley")
@click.option("--system", type=click.Choice(SYSTEMS), required=True)
@click.option("-o", "--output", type=click.Path(dir_okay=False), required=True)
@click.option("--k", "k", type=click.FloatRange(0, 100), default=1.0, show_default=True)
@click.option("--k-soft", type=click.FloatRange(0.01, 100), default=1.0, show_default=True)
@click.option("--k-v", type=click.FloatRange(0, 100), default=1.0, show_default=True)
@click.option("--no-feedforward", is_flag=True, help="no curvature feed-forward atan(Lκ)")
def train_stanley_cmd(
    system: str, output: str, k: float, k_soft: float, k_v: float, no_feedforward: bool
) -> None:
    """Write Stanley's law (an analytic controller block) as a policy file, for
    ``abfcert train barrier --policy`` (no training: the law is fixed by its gains)."""
    from dataclasses import asdict

    from abfcert.cli.paths import output_path
    from abfcert.learn.instance import INSTANCES
    from abfcert.learn.policy import save_policy
    from abfcert.learn.progress import say
    from abfcert.learn.stanley import StanleyGains, stanley_block

    inst = INSTANCES[_system(system)]
    g = StanleyGains(k=k, k_soft=k_soft, k_v=k_v, feedforward=not no_feedforward)
    out = output_path(output, what="policy", option="--output")
    save_policy(out, stanley_block(inst, g), {"gains": asdict(g)}, _command())
    say(f"policy: {out} (Stanley, k = {k}, k_soft = {k_soft}, k_v = {k_v})")


@train.command("mpc")
@click.option("--system", type=click.Choice(["kinematic", "dynamic"]), required=True)
@click.option("-o", "--output", type=click.Path(dir_okay=False), required=True)
@click.option("--horizon", type=click.IntRange(1, 200), default=20, show_default=True)
@click.option(
    "--dt", type=click.FloatRange(min=0.0, min_open=True, max=1.0), default=0.05, show_default=True
)
def train_mpc_cmd(system: str, output: str, horizon: int, dt: float) -> None:
    """Write the linear MPC (an external controller block: the checker cannot bound it) as a
    policy file, for ``abfcert train barrier --policy`` (the sampled mode's estimate)."""
    from dataclasses import replace as dc_replace

    from abfcert.cli.paths import output_path
    from abfcert.learn.instance import INSTANCES
    from abfcert.learn.mpc import MPCConfig, config_parameters, mpc_block
    from abfcert.learn.policy import save_policy
    from abfcert.learn.progress import say

    inst = INSTANCES[_system(system)]
    cfg = dc_replace(MPCConfig(), horizon=horizon, dt=dt)
    out = output_path(output, what="policy", option="--output")
    save_policy(out, mpc_block(inst, cfg), {"mpc": config_parameters(cfg)}, _command())
    say(f"policy: {out} (linear MPC, horizon {horizon} × {dt:g} s; external: sampled mode only)")


@train.command("barrier")
@click.option("--system", type=click.Choice(SYSTEMS), required=True)
@click.option(
    "--policy",
    "policy_path",
    type=click.Path(dir_okay=False, exists=True),
    required=True,
    help="policy file (ours, or a candidate)",
)
@click.option("-o", "--output", type=click.Path(dir_okay=False), required=True)
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--run-dir", type=click.Path(file_okay=False), default=None)
@click.option("--resume", is_flag=True, help="continue the run in --run-dir")
@click.option(
    "--rounds",
    type=click.IntRange(0, 1000),
    default=None,
    help="most adversarial rounds [default: 50]",
)
@click.option("--workers", type=click.IntRange(1, 64), default=2, show_default=True)
@click.option("--no-final-check", is_flag=True, help="skip the final full check")
@click.option(
    "--no-speed-check",
    is_flag=True,
    help="do not refuse a policy whose acceleration points out of the domain at the speed caps",
)
@click.option(
    "--hold",
    type=click.FloatRange(min=0.0, min_open=True, max=1.0),
    default=None,
    help="certify the sample-and-hold loop with this control period in s (the env's step, "
    "0.01) instead of the continuous-time loop; every adversarial round targets it",
)
@click.option(
    "--precision",
    type=click.Choice(["float32", "float64"]),
    default=None,
    help="the arithmetic the policy network executes in (float32: as torch runs it; "
    "the checker encloses its rounding) [default: the exact network]",
)
@click.option(
    "--set",
    "overrides",
    multiple=True,
    metavar="KEY=VALUE",
    help="override one of the preset's barrier settings (a field of BarrierConfig, or "
    "safe.X / weights.X); repeatable, applied in order",
)
@click.option("--toy", is_flag=True, hidden=True, help="toy sizes (tests, smoke runs)")
def train_barrier_cmd(
    system: str,
    policy_path: str,
    output: str,
    seed: int,
    run_dir: str | None,
    resume: bool,
    rounds: int | None,
    workers: int,
    no_final_check: bool,
    no_speed_check: bool,
    hold: float | None,
    precision: str | None,
    overrides: tuple[str, ...],
    toy: bool,
) -> None:
    """Stages 2–5: safe/unsafe data, barrier (loss 5), adversarial rounds, final check."""
    from abfcert.learn.policy import load_policy

    sysname = _system(system)
    block = load_policy(Path(policy_path))
    _barrier_stage(
        block,
        Path(output),
        seed,
        Path(run_dir) if run_dir else None,
        resume,
        rounds,
        workers,
        not no_final_check,
        toy,
        not no_speed_check,
        system=sysname,
        hold=hold,
        precision=precision,
        overrides=overrides,
    )


__all__ = ["train"]
_ = json
