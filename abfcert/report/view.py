"""The report's content as plain data for the template: tables and sentences, no HTML.

Words follow the certificate's evidence. In sampled mode nothing is called proved: checks
that passed read "holds (estimate)", the rest "not established", and certified cells are
"certified (estimated)".
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from abfcert.report.fmt import box, num, pct, point, yes_no
from abfcert.schema.certificate import BoxCheck, LeakingRegion, Predicate, SampleStats, Witness

MAX_WITNESS_ROWS = 200


@dataclass(frozen=True)
class Words:
    """Mode-dependent vocabulary."""

    sampled: bool

    def ok(self, flag: bool | None) -> str:
        if flag is None:
            return "not applicable"
        if self.sampled:
            return "holds (estimate)" if flag else "not established"
        return "proved" if flag else "not proved"

    @property
    def certified(self) -> str:
        return "certified (estimated)" if self.sampled else "certified"

    def region_status(self, proven: bool) -> str:
        if proven:
            return "violation (estimated)" if self.sampled else "proven violation"
        return "undecided"


Row = tuple[str, str]


def count_rows(p: Predicate, w: Words) -> list[Row]:
    c = p.counts
    return [
        ("grid cells", f"{p.grid.total:,} ({' × '.join(str(n) for n in p.grid.cells)})"),
        ("outside (B < 0 on the cell)", f"{c.outside:,}"),
        ("inside (B > 0 on the cell)", f"{c.inside:,}"),
        ("boundary (B's bounds contain 0)", f"{c.boundary:,}"),
        (w.certified, f"{c.certified:,}"),
        (f"{w.certified}, with a zero of B established in the cell", f"{c.certified_with_zero:,}"),
        (
            "uncertified (undecided + violation)",
            f"{c.uncertified:,} ({c.undecided:,} + {c.violation:,})",
        ),
        ("cells searched for counterexamples", f"{c.searched:,}"),
    ]


def epsilon_rows(p: Predicate) -> list[Row]:
    e = p.epsilon
    rows: list[Row] = [
        ("ε_cells (all classes)", f"{num(e.cells)} = {e.numerator:,} / {e.denominator:,}"),
    ]
    for k in e.per_class:
        rows.append(
            (
                f"ε_cells, normals along {k.dim}",
                f"{num(k.epsilon)} = {k.uncertified:,} / {k.denominator:,}",
            )
        )
    rows.append(("ε used by the verdict (largest class value)", num(e.verdict_value)))
    rows.append(("ε_area — ESTIMATE (surface-area share of the leaks)", num(e.area_estimate)))
    rows.append(
        (
            "threshold ε_max",
            f"{num(p.verdict.epsilon_max)} (source: {p.verdict.epsilon_max_source})",
        )
    )
    return rows


def run_rows(p: Predicate) -> list[Row]:
    s, g, t = p.settings, p.grid, p.timings
    stages = ", ".join(f"{k} {v:.3g} s" for k, v in t.stages.items())
    return [
        ("mode", s.mode),
        (
            "refinement depth",
            "none (sampled mode: no refinement, as in the paper)"
            if s.mode == "sampled"
            else str(s.depth),
        ),
        ("cells refined", f"{g.refined_cells:,}"),
        ("leaves examined", f"{g.leaves_examined:,}"),
        ("margin τ", f"{s.tau:g} ({s.tau_hex})"),
        ("wall time", f"{t.wall_seconds:.3g} s" + (f" ({stages})" if stages else "")),
    ]


def _witness_text(wt: Witness, dims: list[str]) -> str:
    fixed = ", ".join(f"{k} = {v:.6g}" for k, v in wt.fixed.items())
    return (
        f"B < 0 at ({point(dims, wt.p_minus)}), B > 0 at ({point(dims, wt.p_plus)}); "
        f"L_f B ≤ {wt.lie_upper:.4g} on the box" + (f" with {fixed}" if fixed else "")
    )


def region_rows(p: Predicate, w: Words) -> list[dict[str, Any]]:
    dims = p.grid.dims

    def row(r: LeakingRegion) -> dict[str, Any]:
        return {
            "id": r.id,
            "label": f"R{r.id}",
            "cells": f"{r.cells:,}",
            "share": pct(r.share_of_boundary),
            "box": box(dims, r.box.lo, r.box.hi),
            "worst": num(r.worst_lie_lower),
            "status": w.region_status(r.proven),
            "witness": _witness_text(r.witness, dims) if r.witness else "—",
        }

    return [row(r) for r in p.leaking_regions]


def witness_rows(p: Predicate) -> list[dict[str, str]]:
    dims = p.grid.dims
    return [
        {
            "cell": f"{wt.cell:,}",
            "box": box(dims, wt.box.lo, wt.box.hi, 8),
            "text": _witness_text(wt, dims),
            "hex": f"{wt.lie_upper_hex}",
        }
        for wt in p.witnesses[:MAX_WITNESS_ROWS]
    ]


def _box_check(kind: str, b: BoxCheck, w: Words, bound: str) -> dict[str, str]:
    return {
        "what": f"{kind} box {b.index}",
        "result": w.ok(b.proved),
        "cells": f"{b.cells:,} ({b.failed_cells:,} failed)",
        "worst": f"{bound} {num(b.worst_bound)}"
        + (f" ({b.worst_bound_hex})" if b.worst_bound_hex else ""),
    }


def separation_rows(p: Predicate, w: Words) -> list[dict[str, str]]:
    s = p.separation
    out = [_box_check("unsafe", b, w, "max B_U =") for b in s.unsafe]
    out += [_box_check("initial", b, w, "min B_L =") for b in s.initial]
    return out


def _share(s: SampleStats) -> str:
    if s.count == 0:
        return "no samples in the candidate"
    return f"{pct(s.share)} of {s.count:,}"


def sample_rows(p: Predicate) -> list[Row]:
    s = p.separation
    return [
        ("held-out safe states with B ≥ 0", _share(s.safe_holdout_inside)),
        ("unsafe samples with B < 0", _share(s.unsafe_samples_outside)),
        (
            "volume share of {B ≥ 0} in D",
            f"between {pct(s.volume_share_lower)} and {pct(s.volume_share_upper)} "
            f"(estimate {pct(s.volume_share_estimate)})",
        ),
    ]


def enclosure_rows(p: Predicate, w: Words) -> list[Row]:
    e = p.enclosure
    rows: list[Row] = [
        ("result", w.ok(e.proved)),
        ("cells checked", f"{e.cells_checked:,}"),
        ("cells failing", f"{e.failed:,}"),
    ]
    if e.worst_upper is not None:
        rows.append(("worst B_U on a failing cell", num(e.worst_upper)))
    return rows


def condition_rows(p: Predicate, w: Words) -> list[Row]:
    c = p.condition
    if c.kind == "boundary":
        return [("condition", "L_f B > τ on the boundary cells, where B = 0 (the paper's)")]
    return [
        ("condition", f"L_f B + γ·B > τ with γ = {num(c.gamma)} on every cell of {{B ≥ 0}}"),
        ("cells inside {B ≥ 0} checked", f"{c.interior_cells:,}"),
        ("of which failing", f"{c.interior_failures:,}"),
        ("result inside {B ≥ 0}", w.ok(c.interior_failures == 0)),
    ]


def hidden_rows(p: Predicate, w: Words) -> list[Row]:
    h = p.hidden
    if not h.applies:
        return []
    if p.settings.mode == "sampled":
        return [
            ("hidden states", ", ".join(h.dims)),
            ("at each boundary cell", "those of the nearest recorded full state (§IV-c)"),
            ("box H", (box(h.dims, h.box.lo, h.box.hi) if h.box else "—") + " (not used)"),
            ("assumption", h.assumption or "—"),
        ]
    rows: list[Row] = [
        ("hidden states", ", ".join(h.dims)),
        ("box H", box(h.dims, h.box.lo, h.box.hi) if h.box else "—"),
        ("H invariant (hidden states stay in H)", w.ok(h.proved)),
        ("faces checked / failed", f"{h.faces_checked:,} / {h.failed:,}"),
        ("recorded states outside H", pct(h.recorded_outside_share)),
    ]
    if h.assumption:
        rows.append(("assumption", h.assumption))
    return rows


def precondition_rows(p: Predicate, w: Words) -> list[Row]:
    pre = p.preconditions
    rows: list[Row] = [("barrier is C¹", yes_no(pre.barrier_c1))]
    rows += [
        (f"side condition: {s.description}", f"{w.ok(s.proved)} ({s.boxes:,} boxes)")
        for s in pre.side_conditions
    ]
    rows += [("note", n) for n in pre.notes]
    return rows


def crosscheck_rows(p: Predicate, w: Words) -> list[dict[str, str]]:
    return [
        {
            "name": i.name,
            "passed": "passed" if i.passed else "FAILED",
            "detail": i.detail,
            "abs": num(i.max_abs_error),
            "rel": num(i.max_rel_error),
        }
        for i in p.cross_check.items
    ]


def _show(v: float | str | None) -> str:
    return num(v) if isinstance(v, float | int) or v is None else str(v)


def claims_rows(p: Predicate) -> list[dict[str, str]]:
    return [
        {
            "name": c.name,
            "claimed": _show(c.claimed),
            "derived": _show(c.derived),
            "agrees": yes_no(c.agrees),
        }
        for c in p.candidate_claims
    ]


def sampled_rows(p: Predicate) -> list[Row]:
    s = p.sampled
    if s is None:
        return []
    rows: list[Row] = [(f"constant {k}", num(v)) for k, v in s.constants.items()]
    rows += [
        ("transitions sha256", s.transitions_sha256 or "—"),
        ("cells queried", f"{s.queried_cells:,}"),
        ("cells without data near enough (uncertified)", f"{s.cells_without_data:,}"),
        ("largest query distance", num(s.max_distance)),
    ]
    verdicts = {True: "within", False: "EXCEEDED", None: "not compared"}
    for c in s.constant_checks:
        rows.append(
            (
                f"asserted {c.name} vs data",
                f"{_show(c.claimed)} vs {_show(c.derived)} ({verdicts[c.agrees]})",
            )
        )
    return rows


def setting_rows(p: Predicate) -> list[Row]:
    return [
        (k, " ".join(map(str, v)) if isinstance(v, list) else str(v))
        for k, v in p.settings.model_dump().items()
    ]
