"""``render_report``: a certificate (and optionally its candidate) → one self-contained HTML file.

The page is rendered by jinja2 with autoescaping from ``templates/``; figures are inline PNG
data URIs; a Content-Security-Policy forbids every fetch, and the page carries no script. It
never claims more than the certificate (:mod:`abfcert.report.headline`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import jinja2

from abfcert.attest import write_atomic
from abfcert.errors import InputError
from abfcert.report import fmt, view
from abfcert.report.evaluation import (
    SIMULATION_NOTICE,
    EvaluationView,
    check_evaluation_matches,
    escape_figure,
    tracking_figure,
    trajectories_figure,
)
from abfcert.report.figures import barrier_figures, lie_figure
from abfcert.report.headline import headline
from abfcert.report.monitor import MonitorView, monitor_figure
from abfcert.report.plotting import Figure
from abfcert.report.resources import MAIN_TEMPLATE, templates_dir
from abfcert.report.scene import build_scene, check_candidate_matches
from abfcert.report.shapes import check_shapes
from abfcert.report.signature import SignatureInfo
from abfcert.report.trajectories import rows as trajectory_rows
from abfcert.report.trajectories import trajectory_figure, usable
from abfcert.schema.candidate import Candidate, Trajectory
from abfcert.schema.certificate import Predicate, Statement
from abfcert.schema.io import validate

MAX_REPORT_BYTES = 10 * 1024 * 1024


@dataclass(frozen=True)
class ReportInfo:
    """What was written: where, how big, the verdict words used, the figures and sections."""

    path: Path
    size_bytes: int
    evidence: str
    klass: str
    figures: tuple[str, ...]
    sections: tuple[str, ...]
    notes: tuple[str, ...]
    signature_verified: bool = True  # False: rendered without verifying the signature


@lru_cache(maxsize=4)
def _environment(directory: str) -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(directory),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )
    env.filters.update(num=fmt.num, pct=fmt.pct, yes_no=fmt.yes_no)
    return env


def parse_statement(statement: dict[str, Any]) -> Predicate:
    """The predicate of a statement dict, validated (:class:`InputError` naming the field)."""
    st = validate(Statement, statement, what="certificate")
    digests = {s.digest.get("sha256") for s in st.subject}
    if st.predicate.candidate.sha256 not in digests:
        raise InputError(
            "certificate is inconsistent: the subject digest is not the candidate's sha256"
        )
    check_shapes(st.predicate)
    return st.predicate


def _candidate_status(c: Candidate | None, sha256: str | None) -> str:
    if c is None:
        return "not given: figures show the certificate's own cell decisions only"
    if sha256 is None:
        return "given (name, domain and grid match the certificate; the file hash was not checked)"
    return "given; its sha256 matches the certificate"


def build_context(
    pred: Predicate,
    *,
    candidate: Candidate | None,
    signature: SignatureInfo | None,
    candidate_sha256: str | None = None,
    trajectories: Sequence[Trajectory] = (),
    monitor: MonitorView | None = None,
    evaluation: EvaluationView | None = None,
) -> dict[str, Any]:
    """Everything the template shows, and the figure list (for :class:`ReportInfo`)."""
    head = headline(pred)
    if candidate is not None:
        check_candidate_matches(pred, candidate, candidate_sha256)
    if evaluation is not None:
        check_evaluation_matches(pred, evaluation)
    words = view.Words(head.sampled)
    sc = build_scene(pred, candidate)
    trajs = [*(candidate.samples.trajectories if candidate else []), *trajectories]
    pts, names, skipped = usable(trajs, tuple(pred.grid.dims))
    figures: list[Figure] = barrier_figures(sc, pts)
    lie = lie_figure(pred)
    traj_fig = trajectory_figure(sc, pts, names) if pts else None
    mon_fig = monitor_figure(sc, monitor) if monitor is not None else None
    ev_figs: dict[str, Figure | None] = {"escapes": None, "trajectories": None, "tracking": None}
    if evaluation is not None:
        ev_figs = {
            "escapes": escape_figure(evaluation),
            "trajectories": trajectories_figure(sc, evaluation),
            "tracking": tracking_figure(evaluation),
        }
    return {
        "pred": pred,
        "head": head,
        "signature": signature,
        "words": words,
        "candidate_status": _candidate_status(candidate, candidate_sha256),
        "units": {d: u for d, u in (candidate.system.units.items() if candidate else [])},
        "counts": view.count_rows(pred, words),
        "epsilon": view.epsilon_rows(pred),
        "run": view.run_rows(pred),
        "barrier_figures": figures,
        "lie_figure": lie,
        "regions": view.region_rows(pred, words),
        "witnesses": view.witness_rows(pred),
        "witnesses_cap": view.MAX_WITNESS_ROWS,
        "separation": view.separation_rows(pred, words),
        "samples": view.sample_rows(pred),
        "enclosure": view.enclosure_rows(pred, words),
        "condition": view.condition_rows(pred, words),
        "hidden": view.hidden_rows(pred, words),
        "preconditions": view.precondition_rows(pred, words),
        "crosscheck": view.crosscheck_rows(pred, words),
        "claims": view.claims_rows(pred),
        "sampled": view.sampled_rows(pred),
        "settings": view.setting_rows(pred),
        "trajectory_figure": traj_fig,
        "trajectory_rows": trajectory_rows(sc, pts, names) if pts else [],
        "trajectories_skipped": skipped,
        "monitor": monitor,
        "monitor_figure": mon_fig,
        "evaluation": evaluation,
        "evaluation_figures": ev_figs,
        "evaluation_rows": evaluation.rows() if evaluation is not None else [],
        "evaluation_settings": evaluation.setting_rows() if evaluation is not None else (),
        "simulation_notice": SIMULATION_NOTICE,
        "notes": list(sc.notes),
    }


def _figure_keys(ctx: dict[str, Any]) -> tuple[str, ...]:
    figs = [
        *ctx["barrier_figures"],
        ctx["lie_figure"],
        ctx["trajectory_figure"],
        ctx["monitor_figure"],
        *ctx["evaluation_figures"].values(),
    ]
    return tuple(f.key for f in figs if f is not None)


def _sections(ctx: dict[str, Any]) -> tuple[str, ...]:
    out = ["verdict", "numbers", "barrier"]
    if ctx["lie_figure"] is not None:
        out.append("lie")
    out += ["regions", "separation", "crosscheck", "claim"]
    if ctx["sampled"]:
        out.append("sampled")
    if ctx["trajectory_figure"] is not None:
        out.append("trajectories")
    if ctx["monitor_figure"] is not None:
        out.append("monitor")
    if ctx["evaluation"] is not None:
        out.append("evaluation")
    out.append("provenance")
    return tuple(out)


def render_html(statement: dict[str, Any], **kwargs: Any) -> tuple[str, dict[str, Any]]:
    """The report's HTML and its context (see :func:`render_report` for the arguments)."""
    pred = parse_statement(statement)
    ctx = build_context(pred, **kwargs)
    ctx["sections"] = _sections(ctx)
    template = _environment(str(templates_dir())).get_template(MAIN_TEMPLATE)
    return template.render(**ctx), ctx


def render_report(
    statement: dict[str, Any],
    *,
    candidate: Candidate | None,
    signature: SignatureInfo | None,
    out_path: Path,
    candidate_sha256: str | None = None,
    trajectories: Sequence[Trajectory] = (),
    monitor: MonitorView | None = None,
    evaluation: EvaluationView | None = None,
) -> ReportInfo:
    """Write the HTML safety report for ``statement`` (an in-toto Statement dict) atomically.

    ``candidate`` (the certified candidate; refused unless its name, domain and grid match,
    and its ``candidate_sha256`` when given) adds B's surface, contours, the unsafe and initial
    sets and the candidate's trajectories; ``trajectories`` adds more (e.g. from an evaluation
    file); ``monitor`` adds the monitor section; ``evaluation`` (refused unless it records the
    certificate's candidate sha256) adds the controller comparison. ``signature`` is what the caller established
    about the envelope (``None``: the statement was not read from a signed file).
    """
    html, ctx = render_html(
        statement,
        candidate=candidate,
        signature=signature,
        candidate_sha256=candidate_sha256,
        trajectories=trajectories,
        monitor=monitor,
        evaluation=evaluation,
    )
    data = html.encode("utf-8")
    if len(data) > MAX_REPORT_BYTES:
        raise InputError(f"the report would be {len(data):,} bytes (limit {MAX_REPORT_BYTES:,})")
    out = Path(out_path)
    write_atomic(out, data)
    head = ctx["head"]
    return ReportInfo(
        path=out,
        size_bytes=len(data),
        evidence=head.evidence,
        klass=head.klass,
        figures=_figure_keys(ctx),
        sections=ctx["sections"],
        notes=tuple(ctx["notes"]),
        signature_verified=signature is None or signature.verified,
    )
