"""``abfcert evaluate CANDIDATE --controllers neural,stanley,mpc``: closed-loop statistics
(escape and unsafe rates with Wilson 95 % intervals, tracking, solve times) as a schema'd JSON
file, and figures. Simulation, not proof (see :mod:`abfcert.learn.evaluate`)."""

from __future__ import annotations

import json
from pathlib import Path

import click

from abfcert.errors import InputError


def _controllers(text: str) -> list[str]:
    from abfcert.learn.evaluate import CONTROLLERS

    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise InputError("--controllers needs at least one name", field="--controllers")
    bad = [n for n in names if n not in CONTROLLERS]
    if bad:
        raise InputError(
            f"unknown controller(s) {', '.join(map(repr, bad))} (known: {', '.join(CONTROLLERS)})",
            field="--controllers",
        )
    if len(set(names)) != len(names):
        raise InputError("--controllers names a controller twice", field="--controllers")
    return names


@click.command(
    "evaluate",
    epilog="""\b
Exit codes:
  0  the evaluation was written
  2  bad input: malformed, hostile or unsupported candidate, bad arguments
  3  internal error (a bug in abfcert; ABFCERT_DEBUG=1 shows the traceback)""",
)
@click.argument("candidate", type=click.Path(dir_okay=False))
@click.option(
    "--controllers",
    default="neural,stanley,mpc",
    show_default=True,
    help="comma-separated: neural (the candidate's own), stanley, stanley_noff "
    "(no curvature feed-forward), mpc",
)
@click.option(
    "-n",
    "--trajectories",
    type=click.IntRange(1, 1_000_000),
    default=1000,
    show_default=True,
    help="initial states inside {B ≥ 0}",
)
@click.option(
    "--seconds",
    type=click.FloatRange(0.01, 600.0),
    default=3.0,
    show_default=True,
    help="simulated time T per trajectory",
)
@click.option(
    "--track-seconds",
    type=click.FloatRange(0.01, 3600.0),
    default=None,
    help="length of the tracking run [default: the whole evaluation path at the target speed]",
)
@click.option(
    "--within",
    type=click.Choice(["barrier", "initial"]),
    default="barrier",
    show_default=True,
    help="draw the initial states over the whole domain or the candidate's initial set "
    "(always inside {B ≥ 0})",
)
@click.option("--seed", type=int, default=0, show_default=True)
@click.option(
    "-o",
    "--output",
    default="evaluation.json",
    show_default=True,
    type=click.Path(dir_okay=False),
    help="the evaluation JSON (schemas/evaluation.schema.json)",
)
@click.option(
    "--figures",
    type=click.Path(file_okay=False),
    default=None,
    help="directory for trajectories.png, tracking.png, escape_rates.png",
)
@click.option("--quiet", is_flag=True, help="no progress bars")
def evaluate(
    candidate: str,
    controllers: str,
    trajectories: int,
    seconds: float,
    track_seconds: float | None,
    within: str,
    seed: int,
    output: str,
    figures: str | None,
    quiet: bool,
) -> None:
    """Simulate controllers from states inside the candidate's barrier (random and
    worst-case curvature) and measure escapes, unsafe runs, tracking and solve times."""
    from abfcert.attest.files import write_atomic
    from abfcert.cli.paths import output_path
    from abfcert.learn.evaluate import evaluate as run_evaluation
    from abfcert.learn.progress import say
    from abfcert.schema import load_candidate, read_bytes

    names = _controllers(controllers)
    out = output_path(output, what="evaluation", option="--output", inputs=[candidate])
    if figures is not None and Path(figures).exists() and not Path(figures).is_dir():
        raise InputError(f"{figures} is not a directory", field="--figures")
    data = read_bytes(candidate, what="candidate")
    cand = load_candidate(data)
    ev, run = run_evaluation(
        cand,
        data,
        names,
        n=trajectories,
        seconds=seconds,
        seed=seed,
        track_seconds=track_seconds,
        within=within,
        show=not quiet,
    )
    text = json.dumps(ev.model_dump(mode="json"), indent=1, allow_nan=False) + "\n"
    write_atomic(out, text.encode())
    if figures is not None:
        from abfcert.learn.evaluation_figures import write_all

        assert run.setup is not None
        for p in write_all(run.setup, ev, run, Path(figures)):
            say(f"figure: {p}")
    for c in ev.controllers:
        parts = []
        for sc in c.scenarios:
            e, u = sc.escaped, sc.unsafe
            parts.append(
                f"{sc.kappa} κ: escaped {e.count}/{e.n} ({100 * e.share:.1f} %, "
                f"95 % CI {100 * e.ci_low:.1f}–{100 * e.ci_high:.1f}), unsafe {u.count}"
            )
        t = c.tracking
        say(
            f"{c.name}: {'; '.join(parts)}; tracking mean |d_e| {t.mean_abs_d_e:.3f} m "
            f"(max {t.max_abs_d_e:.3f}); {1e3 * c.solve_times.median:.3f} ms/state median"
        )
    say(f"evaluation: {out}")
