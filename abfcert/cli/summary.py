"""Human summaries of certificates for the terminal."""

from __future__ import annotations

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from abfcert.schema import certificate as cm


def _pct(x: float | None) -> str:
    return "n/a" if x is None else f"{100 * x:.3f} %"


def _cross(pred: cm.Predicate) -> str:
    cc = pred.cross_check
    if not cc.performed:
        return f"not performed ({cc.reason})"
    return "passed" if cc.passed else "FAILED"


COUNT_COLUMNS = (
    "outside",
    "inside",
    "boundary",
    "certified",
    "with zero",
    "undecided",
    "violation",
)


def _header(pred: cm.Predicate, console: Console) -> None:
    g = pred.grid
    console.print(
        f"[bold]{pred.candidate.name}[/bold]  (candidate sha256 {pred.candidate.sha256[:16]}…)"
    )
    st = pred.settings
    extras = "".join(  # the refinement and Lie-bound options, when not the defaults
        f", {label} {value}"
        for label, value, default in (
            ("split", st.split, "all"),
            ("Lie bound", st.lie_bound, "interval"),
            ("monotone controls", "yes" if st.monotone_controls else "no", "no"),
            ("disturbances split", "yes" if st.split_disturbances else "no", "no"),
            ("side-condition leaf budget", f"{st.side_leaves_per_cell:,}/cell", "0/cell"),
        )
        if value != default
    )
    console.print(
        f"grid {' × '.join(map(str, g.cells))} = {g.total:,} cells over ({', '.join(g.dims)}); "
        f"mode {st.mode}, τ = {st.tau:g}{extras}"
    )
    ref = pred.refinement
    if ref is not None:
        # a cyclic level halves one axis; the depth limit counts halvings of every axis
        limit = f"max {ref.max_depth}" if st.split == "all" else f"max {ref.max_depth} per axis"
        console.print(
            f"adaptive refinement: {ref.open_cells:,} open cells, {ref.leaves_examined:,} leaves, "
            f"deepest level {len(ref.depth_needed) - 1} ({limit}), leaf budget "
            f"{ref.leaf_budget_per_cell:,}/cell, exhausted on {ref.budget_exhausted:,} cells"
        )


def _counts(pred: cm.Predicate, console: Console) -> None:
    c, e = pred.counts, pred.epsilon
    t = Table(show_header=True, header_style="bold", box=None, pad_edge=False)
    for col in COUNT_COLUMNS:
        t.add_column(col, justify="right")
    values = (c.outside, c.inside, c.boundary, c.certified, c.certified_with_zero)
    t.add_row(*(f"{x:,}" for x in (*values, c.undecided, c.violation)))
    console.print(t)
    per = ", ".join(
        f"{k.dim}: {_pct(k.epsilon)} ({k.uncertified}/{k.denominator})" for k in e.per_class
    )
    console.print(
        f"ε_cells = {_pct(e.cells)} ({e.numerator:,}/{e.denominator:,}); per orientation class: {per}"
    )
    console.print(f"ε_area ≈ {_pct(e.area_estimate)} [dim](an estimate)[/dim]")


def _proofs(pred: cm.Predicate, console: Console) -> None:
    sep = pred.separation
    console.print(
        f"separation {'proved' if sep.proved else 'NOT proved'}; enclosure {'proved' if pred.enclosure.proved else 'FAILED'}; "
        f"cross-check {_cross(pred)}"
    )
    if sep.safe_holdout_inside.share is not None:
        console.print(
            f"held-out safe states inside {{B ≥ 0}}: {_pct(sep.safe_holdout_inside.share)} of {sep.safe_holdout_inside.count:,}"
        )
    if pred.hidden.applies:
        dims = ", ".join(pred.hidden.dims)
        console.print(
            f"hidden states {dims}: those of the nearest recorded full state (H not used)"
            if pred.settings.mode == "sampled"
            else f"hidden states {dims}: invariance {'proved' if pred.hidden.proved else 'NOT proved'}"
        )


def _regions(pred: cm.Predicate, console: Console) -> None:
    if not pred.leaking_regions:
        return
    lt = Table(
        title=f"largest leaking regions ({pred.regions_total} in all)",
        box=None,
        header_style="bold",
    )
    for col in ("#", "cells", "share", "worst L_f B", "proven", "box"):
        lt.add_column(col)
    for r in pred.leaking_regions[:5]:
        box = ", ".join(f"[{a:.3g}, {b:.3g}]" for a, b in zip(r.box.lo, r.box.hi, strict=True))
        lt.add_row(
            str(r.id),
            f"{r.cells:,}",
            _pct(r.share_of_boundary),
            "n/a" if r.worst_lie_lower is None else f"{r.worst_lie_lower:.3g}",
            "yes" if r.proven else "undecided",
            box,
        )
    console.print(lt)


def _verdict(pred: cm.Predicate, console: Console) -> None:
    v = pred.verdict
    color = {"barrier": "green", "almost-barrier": "yellow", "rejected": "red"}[v.klass]
    eps = "n/a" if v.epsilon is None else f"{100 * v.epsilon:.3f} %"
    line = v.summary or f"{v.evidence} {v.klass}"
    console.print(f"verdict: [bold {color}]{escape(line)}[/bold {color}]")
    console.print(
        f"  evidence {v.evidence}; ε = {eps}, ε_max = {v.epsilon_max:g} from "
        f"{v.epsilon_max_source}; required '{' '.join(v.require)}': "
        f"{'met' if v.meets_requirement else 'NOT met'}"
    )
    for r in v.reasons:
        console.print(f"  - {r}")
    console.print(f"claim: {pred.claim.text}")
    for a in pred.claim.assumptions:
        console.print(f"  assumes: {a}")


def print_summary(
    pred: cm.Predicate,
    console: Console,
    *,
    signature: str | None = None,
    timing_label: str = "wall time",
    engine: str | None = None,
) -> None:
    """The certificate in a screenful: grid and refinement, counts and ε, the proofs, the
    leaking regions, the verdict and claim, then where it was written and how long it took."""
    for section in (_header, _counts, _proofs, _regions, _verdict):
        section(pred, console)
    if signature:
        console.print(signature)
    on = f" on {escape(engine)}" if engine else ""  # an execution detail: not in the payload
    console.print(f"[dim]{timing_label} {pred.timings.wall_seconds:.1f} s{on}[/dim]")
