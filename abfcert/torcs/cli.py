"""``abfcert torcs …``: setup, doctor, train, drive, record, answer.

A click group the main CLI attaches; until then ``python -m abfcert.torcs …``. Every command
prints progress to stderr and ends with a summary or one clear error line (exit 2 for bad
input, 1 for a run that failed).
"""

from __future__ import annotations

import functools
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import click

from abfcert.errors import AbfcertError

F = TypeVar("F", bound=Callable[..., Any])


def _say(msg: str) -> None:
    click.echo(msg, err=True)


def _one_line_errors(fn: F) -> F:
    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except AbfcertError as e:
            click.echo(f"error: {e.one_line()}", err=True)
            sys.exit(e.exit_code)
        except KeyboardInterrupt:
            click.echo("interrupted", err=True)
            sys.exit(130)

    return wrapper  # type: ignore[return-value]


@click.group(name="torcs")
def torcs() -> None:
    """Real TORCS as a black-box simulator: install it, drive it, record from it."""


@torcs.command()
@click.option("--no-apt", is_flag=True, help="Never call apt-get (fail if packages are missing).")
@click.option("--no-smoke", is_flag=True, help="Skip the final smoke-test race.")
@_one_line_errors
def setup(no_apt: bool, no_smoke: bool) -> None:
    """Install TORCS (apt), fetch its headers, build and install the abfcert robot."""
    from abfcert.torcs.setup import setup as run_setup

    where = run_setup(allow_apt=not no_apt, say=_say, smoke=not no_smoke)
    _say(f"TORCS is ready ({where.root})")


@torcs.command()
@click.option("--no-launch", is_flag=True, help="Do not start a test race.")
@_one_line_errors
def doctor(no_launch: bool) -> None:
    """Say what is present and what is missing."""
    from abfcert.torcs.doctor import diagnose, render

    checks = diagnose(launch=not no_launch)
    click.echo(render(checks))
    if not all(c.ok for c in checks if c.required):
        sys.exit(1)


@torcs.command()
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="Where to write the policy JSON.",
)
@click.option("--track", default="g-track-1", show_default=True)
@click.option("--steps", default=150_000, show_default=True, help="SAC environment steps.")
@click.option("--seed", default=0, show_default=True)
@click.option("--eval-every", default=10_000, show_default=True)
@click.option(
    "--starts",
    type=click.Choice(["grid", "recovery"]),
    default="grid",
    show_default=True,
    help="grid: episodes from rest at grid positions (the paper's); recovery: 10 s episodes "
    "from poses off the path (state resets; RECOVERY_STARTS).",
)
@click.option(
    "--log",
    "log_path",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Training log (JSON); default: OUTPUT with .log.json.",
)
@_one_line_errors
def train(
    output: Path,
    track: str,
    steps: int,
    seed: int,
    eval_every: int,
    starts: str,
    log_path: Path | None,
) -> None:
    """Train the SAC driving policy at 20 m/s and export its deterministic actor."""
    from dataclasses import replace

    from abfcert.torcs.train import RECOVERY_STARTS, TrainConfig
    from abfcert.torcs.train import train as run_train

    base = RECOVERY_STARTS if starts == "recovery" else TrainConfig()
    cfg = replace(base, track=track, steps=steps, seed=seed, eval_every=eval_every)
    log_path = log_path or output.with_suffix(".log.json")
    _, log = run_train(cfg, output, say=_say, log_path=log_path)
    _say(f"best policy (step {log['best_step']}) -> {output}; log -> {log_path}")


@torcs.command()
@click.option(
    "--policy", type=click.Path(exists=True, dir_okay=False, path_type=Path), required=True
)
@click.option("--track", default="g-track-1", show_default=True)
@click.option("--laps", default=2, show_default=True, help="Laps per run.")
@click.option(
    "--start",
    "starts",
    multiple=True,
    type=float,
    default=(100.0,),
    show_default=True,
    help="Grid positions (distance to start, m); repeat for several runs.",
)
@click.option(
    "--json",
    "json_out",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Write the lap statistics here.",
)
@_one_line_errors
def drive(
    policy: Path, track: str, laps: int, starts: tuple[float, ...], json_out: Path | None
) -> None:
    """Drive a policy for whole laps and print lap statistics."""
    from abfcert.torcs.evaluate import drive_laps, policy_actor, summarise
    from abfcert.torcs.policy import load

    actor = policy_actor(load(policy))
    runs = []
    for start in starts:
        run = drive_laps(actor, track=track, start=start, laps=laps)
        _say(
            f"start {start:g} m: {run.laps_completed}/{laps} laps, mean |d_e| "
            f"{run.mean_abs_d_e:.3f} m, ended: {run.ended}"
        )
        runs.append(run)
    summary = summarise(runs)
    if json_out:
        json_out.write_text(json.dumps(summary, indent=1) + "\n")
    click.echo(
        f"laps {summary['laps_completed']}/{summary['laps_attempted']}, mean |d_e| "
        f"{summary['mean_abs_d_e_m']:.3f} m, mean |θ_e| {summary['mean_abs_theta_e_rad']:.4f} rad, "
        f"mean speed {summary['mean_speed_mps']:.2f} m/s, max damage {summary['max_damage']:g}"
    )


@torcs.command()
@click.option(
    "--policy", type=click.Path(exists=True, dir_okay=False, path_type=Path), required=True
)
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), required=True)
@click.option("--track", default="g-track-1", show_default=True)
@click.option("--episodes", default=16, show_default=True)
@click.option("--steps", default=2500, show_default=True, help="Steps per episode at most.")
@click.option("--seed", default=0, show_default=True)
@_one_line_errors
def record(policy: Path, output: Path, track: str, episodes: int, steps: int, seed: int) -> None:
    """Record transitions of a policy from grid starts (a TransitionSet plus extras)."""
    from abfcert.torcs.policy import load
    from abfcert.torcs.record import record_grid, write

    ts, extras = record_grid(
        load(policy), track=track, episodes=episodes, max_steps=steps, seed=seed, say=_say
    )
    extras_path = write(ts, extras, output)
    click.echo(f"{len(ts.state)} transitions -> {output} (extras: {extras_path})")


@torcs.command()
@click.argument("queries", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option(
    "--policy",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="The certified policy (state mode drives it).",
)
@click.option(
    "--mode",
    type=click.Choice(["grid", "local", "state"]),
    default="grid",
    show_default=True,
    help="grid: nearest recorded transitions; local: affine fit of the nearest recorded "
    "transitions; state: place TORCS at each query.",
)
@click.option(
    "--recorded",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="Recorded transitions (grid and local modes).",
)
@click.option("--track", default="g-track-1", show_default=True)
@click.option(
    "--locations",
    default=16,
    show_default=True,
    help="state mode: places along the track the queries cycle through.",
)
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), required=True)
@_one_line_errors
def answer(
    queries: Path,
    policy: Path | None,
    mode: str,
    recorded: Path | None,
    track: str,
    locations: int,
    output: Path,
) -> None:
    """Answer the checker's --emit-queries file with transitions."""
    from abfcert.torcs.driver import answer_file

    ts = answer_file(
        queries, policy, mode=mode, recorded=recorded, track=track, locations=locations, say=_say
    )
    output.write_text(ts.model_dump_json() + "\n")
    click.echo(f"{len(ts.state)} transitions ({'exact' if ts.exact else 'nearest'}) -> {output}")


@torcs.command()
@click.option(
    "--policy", type=click.Path(exists=True, dir_okay=False, path_type=Path), required=True
)
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), required=True)
@click.option(
    "--transitions",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Write the final estimate's answers here (default: OUTPUT with .transitions.json).",
)
@click.option(
    "--run-dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("runs/torcs-0"),
    show_default=True,
    help="Run folder (the recorded runs are kept and reused).",
)
@click.option(
    "--mode",
    type=click.Choice(["grid", "local", "state"]),
    default="local",
    show_default=True,
    help="How the sampled checks are answered: nearest recorded transition, local fit of the "
    "recorded ones, or TORCS placed at each query.",
)
@click.option("--seed", default=0, show_default=True)
@click.option("--rounds", type=int, default=None, help="Adversarial rounds at most.")
@click.option("--toy", is_flag=True, help="Toy sizes (smoke runs).")
@_one_line_errors
def barrier(
    policy: Path,
    output: Path,
    transitions: Path | None,
    run_dir: Path,
    mode: str,
    seed: int,
    rounds: int | None,
    toy: bool,
) -> None:
    """Learn and estimate a barrier over (d_e, θ_e) for POLICY from TORCS's transitions."""
    from dataclasses import replace

    from abfcert.attest import write_atomic
    from abfcert.learn.presets import torcs_barrier
    from abfcert.torcs.barrier import RowConfig, run_row

    cfg = torcs_barrier(seed, toy=toy)
    if rounds is not None:
        cfg = replace(cfg, max_rounds=rounds)
    row = RowConfig(mode=mode)
    if toy:
        short = replace(row.train, starts=2, steps=1500)
        row = replace(row, train=short, holdout=replace(short, starts=1, seed=1, offset=0.5))
    keep = transitions or output.with_suffix(".transitions.json")
    for path in (output, keep):
        path.parent.mkdir(parents=True, exist_ok=True)
    out = run_row(
        json.loads(policy.read_text()),
        cfg,
        row,
        run_dir,
        keep_transitions=keep,
        command=" ".join(sys.argv),
        say=_say,
    )
    write_atomic(output, out.run.data)
    p = out.run.final_sampled.predicate
    cells, worst = p.epsilon.cells, p.epsilon.verdict_value
    click.echo(
        f"{output}: estimated certified {'n/a' if cells is None else f'{100 * (1 - cells):.2f} %'} "
        f"of the boundary cells ({p.counts.certified} of {p.counts.boundary}; worst orientation "
        f"class {'n/a' if worst is None else f'{100 * (1 - worst):.2f} %'}); answers -> {keep}"
    )


def main() -> None:
    torcs(prog_name="python -m abfcert.torcs")
