"""``abfcert monitor build|run``: build a signed monitor file, and replay a recorded trace.

Exit codes: ``build`` 0 when the file was written; ``run`` 0 when the trace raised no alert, 1
when it raised at least one (the table lists them); 2 for bad input everywhere — malformed,
hostile or ill-posed files or arguments, and certificates or monitor files whose signature does
not verify. Errors are one line, never a traceback, and nothing is half-written.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import click
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey
from rich.console import Console
from rich.table import Table

from abfcert.errors import InputError, VerificationError

EXIT_HELP = """\b
Exit codes:
  0  build: the monitor file was written / run: no alert
  1  run: the trace raised at least one alert (listed)
  2  bad input: malformed, hostile or ill-posed files or arguments,
     or a certificate or monitor file whose signature does not verify"""

err = Console(stderr=True, highlight=False)
out = Console(highlight=False, soft_wrap=True)


@click.group(epilog=EXIT_HELP)
def monitor() -> None:
    """Runtime safety monitor: which states may reach a leak within N control periods."""


def _signing_key(key: str | None) -> tuple[Ed25519PrivateKey, str]:
    from abfcert.cli.main import _load_private_key  # the same key logic as `abfcert check`

    private, desc = _load_private_key(key)
    assert isinstance(private, Ed25519PrivateKey)
    return private, desc


def _trusted(pubkey: str | None, signer: Ed25519PrivateKey | None) -> list[Ed25519PublicKey]:
    from abfcert import attest

    if pubkey:
        return [attest.load_public_key(pubkey)]
    keys = [attest.load_example_public_key()]
    if signer is not None:
        keys.insert(0, signer.public_key())
    return keys


def _factors(text: str) -> tuple[int, ...] | None:
    if text.strip().lower() == "auto":
        return None
    try:
        fs = tuple(int(x) for x in text.split(","))
    except ValueError:
        raise InputError(f"--grid-refine: {text!r} is not 'auto' or integers like 1,1,16") from None
    if not fs or min(fs) < 1 or max(fs) > 64:
        raise InputError("--grid-refine: factors must be in 1 … 64")
    return fs


def _dt(candidate: bytes, dt: float | None) -> float:
    from abfcert.schema import load_candidate

    loop = load_candidate(candidate).loop
    if dt is not None:
        return dt
    if loop.dt is not None:
        return loop.dt
    raise InputError(
        "the candidate certifies the continuous-time loop, so the control period is not "
        "recorded: give it with --dt (the kinematic environment's is 0.01 s)"
    )


@monitor.command(epilog=EXIT_HELP)
@click.argument("certificate", type=click.Path(dir_okay=False))
@click.option("--candidate", type=click.Path(dir_okay=False), required=True)
@click.option("--steps", type=click.IntRange(1, 254), default=50, show_default=True)
@click.option(
    "--dt",
    type=click.FloatRange(0, 10, min_open=True),
    default=None,
    help="control period (s) [default: the candidate's sample-and-hold period]",
)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False),
    help="monitor path [default: <certificate>.monitor.json]",
)
@click.option(
    "--key",
    type=click.Path(dir_okay=False),
    help="Ed25519 private key (PEM) [default: yours from `abfcert keygen`, else the example key]",
)
@click.option(
    "--pubkey",
    type=click.Path(dir_okay=False),
    help="public key the certificate must verify with [default: the signing key's, the example key]",
)
@click.option("--workers", type=click.IntRange(1, 256), default=None, help="[default: all cores]")
@click.option("--substeps", type=click.IntRange(1, 64), default=4, show_default=True)
@click.option(
    "--refine-depth",
    type=click.IntRange(0, 6),
    default=1,
    show_default=True,
    help="rounds of splitting the boxes that give a cell its level",
)
@click.option(
    "--grid-refine",
    default="auto",
    show_default=True,
    help="sub-cells per certificate cell along each dimension, e.g. 1,1,16, or auto",
)
@click.option(
    "--budget",
    type=click.IntRange(1, 64_000_000),
    default=2_000_000,
    show_default=True,
    help="most sub-cells to bound when --grid-refine is auto",
)
@click.option("--quiet", is_flag=True, help="no progress bar")
def build(
    certificate: str,
    candidate: str,
    steps: int,
    dt: float | None,
    output: str | None,
    key: str | None,
    pubkey: str | None,
    workers: int | None,
    substeps: int,
    refine_depth: int,
    grid_refine: str,
    budget: int,
    quiet: bool,
) -> None:
    """Build the signed monitor of CERTIFICATE (an interval-mode certificate) for --steps periods."""
    from abfcert.check.settings import default_workers
    from abfcert.monitor.make import make_monitor, sign_monitor
    from abfcert.monitor.settings import MonitorSettings
    from abfcert.schema import read_bytes

    cert = read_bytes(certificate, what="certificate")
    cand = read_bytes(candidate, what="candidate")
    settings = MonitorSettings(
        steps=steps,
        dt=_dt(cand, dt),
        substeps=substeps,
        refine_depth=refine_depth,
        grid_refine=_factors(grid_refine),
        fine_budget=budget,
        workers=default_workers() if workers is None else workers,
    )
    private, key_desc = _signing_key(key)
    trusted = _trusted(pubkey, private)
    from abfcert.cli.paths import output_path

    path = output_path(
        output or Path(certificate).with_suffix(".monitor.json"),
        what="monitor",
        option="--output",
        inputs=[certificate, candidate],
    )
    if quiet:
        result = make_monitor(cert, cand, settings, trusted_keys=trusted)
    else:
        result = _with_progress(
            lambda p: make_monitor(cert, cand, settings, trusted_keys=trusted, progress=p)
        )
    sign_monitor(result, private, path)
    c = result.predicate.counts
    g = result.predicate.grid
    total = c.safe_for_horizon + c.may_reach
    out.print(
        f"monitor: {path} (signed with {key_desc})\n"
        f"  horizon {steps} periods of {settings.dt:g} s; {total:,} sub-cells not dangerous: "
        f"{c.safe_for_horizon:,} safe for {steps} steps, {c.may_reach:,} may reach danger "
        f"within {steps}; {c.dangerous:,} dangerous sub-cells\n"
        f"  monitor grid {' × '.join(map(str, g.monitor_cells))} (each certificate cell split "
        f"{' × '.join(map(str, g.refine))}); {c.boxes:,} boxes ({c.refined_cells:,} refined), "
        f"{result.predicate.timings.wall_seconds:.1f} s"
    )


def _with_progress(run: Any) -> Any:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=err,
        transient=True,
    ) as bar:
        task = bar.add_task("verifying", total=None)

        def progress(stage: str, done: int, total: int) -> None:
            bar.update(task, description=stage, completed=done, total=total)

        return run(progress)


def _open(path: str, pubkey: str | None, horizon: int | None) -> Any:
    from abfcert import attest
    from abfcert.monitor.runtime import Monitor

    keys = [attest.load_public_key(pubkey)] if pubkey else None
    try:
        return Monitor.load(path, keys, horizon=horizon)
    except VerificationError as exc:
        raise InputError(f"the monitor file does not verify: {exc.one_line()}") from None


@monitor.command(epilog=EXIT_HELP)
@click.argument("monitor_file", metavar="MONITOR", type=click.Path(dir_okay=False))
@click.argument("trace", type=click.Path(dir_okay=False))
@click.option("--pubkey", type=click.Path(dir_okay=False), help="trusted public key (PEM)")
@click.option(
    "--horizon",
    type=click.IntRange(1, 254),
    default=None,
    help="alert when fewer steps are guaranteed [default: the monitor's N]",
)
@click.option(
    "--json",
    "json_path",
    type=click.Path(dir_okay=False, allow_dash=True),
    help="also write the alerts as JSON ('-': to stdout instead of the table)",
)
def run(
    monitor_file: str, trace: str, pubkey: str | None, horizon: int | None, json_path: str | None
) -> None:
    """Replay TRACE (.csv or .jsonl, states at consecutive sampling instants) through MONITOR."""
    import numpy as np

    from abfcert import attest
    from abfcert.cli.paths import output_path
    from abfcert.monitor.alerts import alerts
    from abfcert.monitor.trace import read_trace

    target = None
    if json_path and json_path != "-":
        target = output_path(
            json_path, what="alerts", option="--json", inputs=[monitor_file, trace]
        )
    m = _open(monitor_file, pubkey, horizon)
    tr = read_trace(trace, m.dims)
    times = tr.times if tr.timed else np.arange(tr.states.shape[0]) * m.dt
    readings = m.check_many(tr.states)
    rep = alerts(readings, times)
    doc = _document(m, trace, rep, tr.timed)
    if json_path == "-":
        click.echo(json.dumps(doc, indent=1, ensure_ascii=False))
    else:
        _table(m, rep, tr.timed)
        if target is not None:
            attest.write_atomic(
                target, (json.dumps(doc, indent=1, ensure_ascii=False) + "\n").encode()
            )
    sys.exit(1 if rep.alerts else 0)


def _document(m: Any, trace: str, rep: Any, timed: bool) -> dict[str, Any]:
    p = m.predicate
    return {
        "monitor": {
            "certificate_sha256": p.certificate.sha256,
            "candidate": p.certificate.candidate_name,
            "steps": m.steps,
            "horizon": m.horizon,
            "dt": m.dt,
            "keyid": m.keyid,
            "key_trusted": m.key_trusted,
            "example_key": m.example_key,
        },
        "trace": {"path": trace, "rows": rep.rows, "times": "recorded" if timed else "row × dt"},
        "alerts": [a.as_dict() for a in rep.alerts],
        "summary": {
            "alerts": len(rep.alerts),
            "reached_danger": rep.reached_danger,
            "contradicted_rows": rep.contradictions,
        },
        "claim": p.claim,
    }


def _short(reason: str) -> str:
    from abfcert.monitor.runtime import REASONS

    labels = ("safe", "may reach danger", "in danger", "outside the grid", "not finite")
    return labels[REASONS.index(reason)] if reason in REASONS else reason


def _table(m: Any, rep: Any, timed: bool) -> None:
    t = Table(title=f"alerts (horizon {m.horizon} steps of {m.dt:g} s)")
    for col in ("#", "rows", "time (s)", "steps at start", "reason", "danger at", "lead"):
        t.add_column(col)
    for k, a in enumerate(rep.alerts, start=1):
        lead = "—" if a.lead_steps is None else f"{a.lead_steps} steps, {a.lead_seconds:.3g} s"
        t.add_row(
            str(k),
            f"{a.start_row}–{a.end_row}",
            f"{a.start_time:.3f}–{a.end_time:.3f}",
            str(a.steps_at_start),
            _short(a.reason),
            "not reached" if a.danger_row is None else f"row {a.danger_row}",
            lead,
        )
    if rep.alerts:
        out.print(t)
    out.print(
        f"{rep.rows:,} rows: {len(rep.alerts)} alerts, {rep.reached_danger} ending in danger"
        + ("" if timed else f" (times are row × {m.dt:g} s)")
    )
    if rep.contradictions:
        out.print(
            f"[bold red]warning[/bold red]: {len(rep.contradictions)} rows were followed by danger "
            "sooner than guaranteed (first row "
            f"{rep.contradictions[0]}): the trace does not follow the monitored model and its "
            "assumptions"
        )
    if m.example_key:
        out.print(
            "[yellow]note:[/yellow] the monitor is signed with the public EXAMPLE key (integrity, not authority)"
        )
