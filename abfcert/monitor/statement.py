"""The monitor's signed statement: subject the certificate, predicate the levels and their claim.

``subject`` is the certificate file (its candidate's name and the SHA-256 of the envelope's
exact bytes), so a monitor is tied to one certificate; the predicate repeats that digest and
the candidate's, and records the grid, N, Δt, the loop, every assumption, the settings, the
levels (compressed like the certificate's decisions, with the digest of the raw bytes) and the
claim sentence. Nothing in a monitor may claim more than that sentence.
"""

from __future__ import annotations

import base64
import hashlib
import zlib
from datetime import UTC, datetime
from typing import Any

import numpy as np

from abfcert.check.environment import dependency_versions, environment, fingerprint
from abfcert.check.grid import Grid
from abfcert.check.payload import ROUNDING
from abfcert.monitor.build import Reachability
from abfcert.monitor.enclosure import PICARD_ITERATIONS
from abfcert.monitor.mesh import Mesh, edges_digest
from abfcert.monitor.settings import MonitorSettings
from abfcert.monitor.source import Source
from abfcert.schema import monitor as mm
from abfcert.schema.certificate import CheckerInfo, Timings

LOOP_TEXT = (
    "sample-and-hold: at each sampling instant the controller reads the state and the "
    "environment applies its output clipped to the actuator box, held constant for one period "
    "Δt; the disturbances may vary arbitrarily within their box during a period"
)


CONTROLS_TEXT = (
    "the saturated controller bounded over each certificate cell × H × W × signals (CROWN for "
    "ReLU networks); each sub-cell and sub-box by CROWN's linear bounds of its cell minimised "
    "and maximised over it (ReLU networks) or its own interval bounds (analytic laws), "
    "intersected with its cell's bound"
)


def encode_levels(levels: np.ndarray) -> mm.Levels:
    raw = np.ascontiguousarray(levels, dtype=np.uint8).tobytes()
    return mm.Levels(
        data=base64.b64encode(zlib.compress(raw, 9)).decode("ascii"),
        sha256=hashlib.sha256(raw).hexdigest(),
    )


def claim_text(src: Source, steps: int, dt: float) -> str:
    """The monitor's claim, in words (see :mod:`abfcert.monitor.levels` for the proof)."""
    c = src.candidate
    w = "".join(f", every {d.name}(t) ∈ [{d.lo:g}, {d.hi:g}]" for d in c.system.disturbances)
    h = ""
    if c.hidden_states:
        proved = src.predicate.hidden.proved
        h = ", every hidden state in H (" + (
            "which they provably never leave)" if proved else "assumed, not proved, to stay in H)"
        )
    return (
        f"For a state at a sampling instant in a cell of level ℓ ≥ 1 (a reading of s = "
        f"min(ℓ − 1, {steps}) safe steps){w}{h}, and the controller's output clipped to the "
        f"actuator box and held for Δt = {dt:g} s, the trajectory over the next s periods "
        f"(s·{dt:g} s) stays in the domain and never touches a cell that the certificate did "
        "not decide inside {B > 0} or certified (its outside, undecided and violating cells); "
        "this holds for the embedded equations."
    )


def _assumptions(src: Source, dt: float) -> mm.Assumptions:
    c = src.candidate
    pred = src.predicate
    hidden = None
    statements = [LOOP_TEXT.replace("Δt", f"Δt = {dt:g} s")]
    for d in c.system.disturbances:
        statements.append(f"{d.name}(t) ∈ [{d.lo:g}, {d.hi:g}] at every instant")
    for s in c.signals:
        statements.append(f"the controller's signal {s.name} lies in [{s.lo:g}, {s.hi:g}]")
    if c.hidden is not None:
        proved = pred.hidden.proved
        hidden = mm.HiddenAssumption(
            dims=list(c.hidden.dims), lo=list(c.hidden.lo), hi=list(c.hidden.hi), proved=proved
        )
        statements.append(
            "the hidden states stay in H "
            + ("(proved by the certificate)" if proved else "(assumed: not proved)")
        )
    if not pred.cross_check.performed:
        statements.append("the candidate's own equations model the vehicle (not cross-checked)")
    return mm.Assumptions(
        loop_text=LOOP_TEXT,
        disturbances=[mm.Range(name=d.name, lo=d.lo, hi=d.hi) for d in c.system.disturbances],
        signals=[mm.Range(name=s.name, lo=s.lo, hi=s.hi) for s in c.signals],
        hidden=hidden,
        equations=dict(c.system.equations),
        parameters=dict(c.system.parameters),
        controls=[mm.Range(name=u.name, lo=u.lo, hi=u.hi) for u in c.system.controls],
        statements=statements,
    )


def build_predicate(
    src: Source, reach: Reachability, s: MonitorSettings, wall_seconds: float
) -> mm.MonitorPredicate:
    pred = src.predicate
    lv = reach.levels
    n = s.steps
    g = pred.grid
    mesh = Mesh.build(Grid.build(list(g.lo), list(g.hi), list(g.cells)), reach.factors)
    counts = np.bincount(lv, minlength=n + 2)
    env = environment()
    return mm.MonitorPredicate(
        issued_at=datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        certificate=mm.CertificateRef(
            sha256=src.envelope_sha256,
            keyid=src.keyid,
            candidate_name=pred.candidate.name,
            candidate_sha256=pred.candidate.sha256,
            evidence=pred.verdict.evidence,
            klass=pred.verdict.klass,
            epsilon=pred.verdict.epsilon,
            decisions_sha256=pred.decisions.sha256,
        ),
        checker=CheckerInfo(
            version=env["abfcert"],
            dependencies=dependency_versions(),
            environment=env,
            fingerprint=fingerprint(env),
        ),
        grid=mm.MonitorGrid(
            dims=list(pred.grid.dims),
            cells=list(pred.grid.cells),
            lo=list(pred.grid.lo),
            hi=list(pred.grid.hi),
            total=pred.grid.total,
            refine=list(mesh.factors),
            monitor_cells=list(mesh.fine.shape),
            monitor_total=mesh.fine.n_cells,
            edges_sha256=edges_digest(mesh.fine),
        ),
        horizon=mm.Horizon(steps=n, dt=s.dt, seconds=n * s.dt),
        assumptions=_assumptions(src, s.dt),
        settings=mm.MonitorSettingsRecord(
            substeps=s.substeps,
            picard_iterations=PICARD_ITERATIONS,
            refine_depth=s.refine_depth,
            controls=CONTROLS_TEXT,
            rounding=ROUNDING,
        ),
        claim=claim_text(src, n, s.dt),
        levels=encode_levels(lv),
        counts=mm.LevelCounts(
            per_level=[int(c) for c in counts],
            dangerous=int(counts[0]),
            safe_for_horizon=int(counts[n + 1]),
            may_reach=int(counts[1 : n + 1].sum()),
            boxes=reach.boxes,
            refined_cells=reach.refined_cells,
            failed_boxes=reach.failed_boxes,
        ),
        rounds=[
            mm.Round(name=r.name, boxes=r.boxes, marked_cells=r.marked_cells, seconds=r.seconds)
            for r in reach.rounds
        ],
        timings=Timings(
            wall_seconds=round(wall_seconds, 3),
            stages={r.name: r.seconds for r in reach.rounds},
        ),
    )


def make_statement(src: Source, predicate: mm.MonitorPredicate) -> dict[str, Any]:
    """The in-toto statement about the certificate file (ready for :func:`abfcert.attest.sign`)."""
    return {
        "_type": mm.STATEMENT_TYPE,
        "subject": [
            {
                "name": f"{src.predicate.candidate.name} (certificate)",
                "digest": {"sha256": src.envelope_sha256},
            }
        ],
        "predicateType": mm.MONITOR_PREDICATE_TYPE,
        "predicate": predicate.model_dump(mode="json"),
    }
