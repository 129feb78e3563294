"""The Python API: ``abfcert.check(...) -> Certificate`` and ``abfcert.verify(...)``.

The learner's adversarial loop calls :func:`check`; the CLI is a thin layer over these.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from rich.console import Console

from abfcert.check.run import CheckResult, check_candidate
from abfcert.check.settings import (
    DEFAULT_DEPTH,
    DEFAULT_EPSILON_MAX,
    DEFAULT_MAX_LEAVES_PER_CELL,
    DEFAULT_MAX_LEAVES_TOTAL,
    DEFAULT_TAU,
    Settings,
    default_workers,
)
from abfcert.check.verify import VerifyReport, verify_certificate
from abfcert.progress import progress_bar

if TYPE_CHECKING:
    from abfcert.check.pool import Engine
    from abfcert.report.render import ReportInfo
from abfcert.schema import read_bytes


def build_settings(
    *,
    depth: int | None = None,
    workers: int | None = None,
    epsilon_max: float | None = None,
    require: tuple[str, str] | None = None,
    mode: str | None = None,
    tau: float | None = None,
    chunk_size: int = 0,
    near_boundary_only: bool = False,
    max_leaves_per_cell: int | None = None,
    max_leaves_total: int | None = None,
    split: str = "all",
    lie_bound: str = "interval",
    split_disturbances: bool = False,
    side_leaves_per_cell: int = 0,
    monotone_controls: bool = False,
) -> Settings:
    return Settings(
        mode=mode or "interval",  # type: ignore[arg-type]
        depth=DEFAULT_DEPTH if depth is None else depth,
        tau=DEFAULT_TAU if tau is None else tau,
        epsilon_max=DEFAULT_EPSILON_MAX if epsilon_max is None else epsilon_max,
        epsilon_max_source="default" if epsilon_max is None else "--epsilon-max",
        require=require or ("proved", "almost-barrier"),
        chunk_size=chunk_size,
        workers=default_workers() if workers is None else workers,
        near_boundary_only=near_boundary_only,
        max_leaves_per_cell=(
            DEFAULT_MAX_LEAVES_PER_CELL if max_leaves_per_cell is None else max_leaves_per_cell
        ),
        max_leaves_total=DEFAULT_MAX_LEAVES_TOTAL if max_leaves_total is None else max_leaves_total,
        split=split,  # type: ignore[arg-type]
        lie_bound=lie_bound,  # type: ignore[arg-type]
        split_disturbances=split_disturbances,
        side_leaves_per_cell=side_leaves_per_cell,
        monotone_controls=monotone_controls,
    )


def check_bytes(
    data: bytes,
    settings: Settings,
    *,
    transitions: Path | None = None,
    show_progress: bool = False,
    console: Console | None = None,
    engine: Engine | None = None,
) -> CheckResult:
    """Run the check on candidate bytes, with a progress bar when asked; the interval mode's
    cell pipeline runs on ``engine`` (default: the process pool)."""
    if settings.mode == "sampled":
        from abfcert.check.sampled import check_sampled

        if transitions is None:
            from abfcert.errors import InputError

            raise InputError(
                "the sampled mode needs --transitions (write the queries with --emit-queries)"
            )
        return check_sampled(data, read_bytes(transitions, what="transitions"), settings)
    if not show_progress:
        return check_candidate(data, settings, engine=engine)
    with progress_bar(console or Console(stderr=True)) as cb:
        return check_candidate(data, settings, progress=cb.cells, stage=cb.stage, engine=engine)


def sign_and_write(statement: dict[str, object], private_key: object, path: Path) -> bytes:
    """Sign the statement and write the DSSE envelope atomically; returns the bytes."""
    from abfcert import attest

    envelope = attest.sign(statement, private_key)  # type: ignore[arg-type]
    attest.write_atomic(path, envelope)
    return envelope


def write_report(
    envelope: bytes,
    candidate: bytes | None,
    path: Path,
    *,
    trusted_keys: list[object] | None = None,
    monitor: object | None = None,
    evaluation: object | None = None,
) -> ReportInfo:
    """Render the HTML safety report of a signed certificate (atomically); ``monitor`` (a
    :class:`abfcert.report.MonitorView`) adds the monitor section, ``evaluation`` (a
    :class:`abfcert.report.EvaluationView`, e.g. from :func:`abfcert.report.read_evaluation`)
    the controller comparison."""
    from abfcert.report import report_from_envelope

    return report_from_envelope(
        envelope,
        candidate,
        path,
        trusted_keys=trusted_keys,  # type: ignore[arg-type]
        monitor=monitor,  # type: ignore[arg-type]
        evaluation=evaluation,  # type: ignore[arg-type]
    )


@dataclass(frozen=True)
class Certificate:
    """A finished check: the statement (payload), its predicate, and the signed envelope."""

    statement: dict[str, object]
    predicate: object
    envelope: bytes | None
    result: CheckResult


def check(
    candidate: str | Path | bytes,
    *,
    settings: Settings | None = None,
    key: object | None = None,
    output: str | Path | None = None,
    transitions: str | Path | None = None,
    engine: Engine | None = None,
    **options: object,
) -> Certificate:
    """Check a candidate (a path or the exact bytes). With ``key`` (an Ed25519 private key)
    the statement is signed, and with ``output`` also written atomically. ``engine`` runs the
    cell pipeline (e.g. ``abfcert.check.cluster.open_engine(scheduler=...)`` for Dask)."""
    data = candidate if isinstance(candidate, bytes) else read_bytes(candidate, what="candidate")
    s = settings or build_settings(**options)  # type: ignore[arg-type]
    result = check_bytes(
        data, s, transitions=Path(transitions) if transitions else None, engine=engine
    )
    envelope = None
    if key is not None:
        from abfcert import attest

        envelope = attest.sign(result.statement, key)  # type: ignore[arg-type]
        if output is not None:
            attest.write_atomic(Path(output), envelope)
    return Certificate(result.statement, result.predicate, envelope, result)


def verify(
    certificate: str | Path | bytes,
    *,
    candidate: str | Path | bytes | None = None,
    pubkey: object | None = None,
    recheck: bool = False,
    transitions: str | Path | bytes | None = None,
    workers: int = 1,
    recheck_sample: int = 0,
    sample_seed: int = 0,
) -> VerifyReport:
    """Audit a certificate (signature, schema, candidate hash, arithmetic) and, with
    ``recheck``, re-run its check; a sampled-mode recheck needs the ``transitions`` it was
    estimated from. ``recheck_sample=N`` re-runs N seeded boundary cells instead."""
    env = (
        certificate
        if isinstance(certificate, bytes)
        else read_bytes(certificate, what="certificate")
    )
    cand = (
        candidate
        if isinstance(candidate, bytes) or candidate is None
        else read_bytes(candidate, what="candidate")
    )
    trans = (
        transitions
        if isinstance(transitions, bytes) or transitions is None
        else read_bytes(transitions, what="transitions")
    )
    return verify_certificate(
        env,
        candidate=cand,
        pubkey=pubkey,  # type: ignore[arg-type]
        do_recheck=recheck,
        transitions=trans,
        workers=workers,
        recheck_sample=recheck_sample,
        sample_seed=sample_seed,
    )
