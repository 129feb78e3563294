"""The controller-comparison section (issue 14; paper Figs. 4a/c, 4d and 5a) from an evaluation
file written by ``abfcert evaluate``.

Simulation, not proof: everything here is drawn from the file as recorded (statistics, and in
newer files a few sample trajectories and the tracking trace); the report never simulates.
The file comes in as :class:`EvaluationView`, built once by :func:`evaluation_view` from its
bytes (strict JSON, the schema, the size limits), and it must be of the very candidate the
certificate covers (:func:`check_evaluation_matches`). B's zero level under the trajectories
is the report's own float64 plotting of the candidate (a picture, never a bound), coloured by
the certificate's cell decisions; without the candidate, the cell decisions alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from matplotlib.lines import Line2D

from abfcert.errors import InputError
from abfcert.report import fmt
from abfcert.report.drawing import ZERO_STYLE, Scene, draw_boxes, draw_codes, fixed_text, frame
from abfcert.report.field import Plane, classified_zero_set, nan_joined, sample
from abfcert.report.plotting import Figure, new_figure, styled, to_data_uri
from abfcert.report.trajectories import controller_style
from abfcert.schema.certificate import Predicate
from abfcert.schema.evaluation import EVALUATION_VERSION, ControllerResult, Evaluation, Scenario
from abfcert.schema.io import parse_json, read_bytes, validate

MAX_EVALUATION_BYTES = 32 * 1024 * 1024
"""Largest evaluation file read (a file at every schema limit is about half of it)."""

SIMULATION_NOTICE = (
    "Simulation, not proof: these numbers and curves come from closed-loop simulations "
    "recorded by abfcert evaluate from sampled initial states and curvature profiles. They "
    "describe those runs; nothing here is covered by the certificate's claim."
)
MODE_STYLE = {"worst": ("-", 1.1), "random": ("--", 0.9)}
MODE_TEXT = {"worst": "worst-case κ (greedy adversary)", "random": "random κ"}
PANEL_COLUMNS = 3


@dataclass(frozen=True)
class EvaluationView:
    """An evaluation file as the report shows it (see the module doc)."""

    evaluation: Evaluation

    @property
    def has_samples(self) -> bool:
        return any(c.samples for c in self.evaluation.controllers)

    @property
    def has_traces(self) -> bool:
        return any(c.trace is not None for c in self.evaluation.controllers)

    def rows(self) -> list[EvaluationRow]:
        """One row per controller and curvature mode."""
        out = []
        for c in self.evaluation.controllers:
            for k, s in enumerate(c.scenarios):
                out.append(EvaluationRow(c, s, first=k == 0, span=len(c.scenarios)))
        return out

    def setting_rows(self) -> tuple[tuple[str, str], ...]:
        ev = self.evaluation
        return (
            ("evaluated candidate", f"{ev.candidate_name} (sha256 {ev.candidate_sha256})"),
            ("system", ev.system),
            (
                "trajectories",
                f"{ev.n_trajectories:,} per controller and curvature mode, {ev.seconds:g} s "
                f"each at Δt = {ev.dt:g} s, seed {ev.seed}",
            ),
            ("initial states", ev.initial_states),
            (
                "evaluation path",
                "curvature "
                + ", ".join(
                    f"{fmt.num(k)} 1/m up to {fmt.num(b)} m"
                    for k, b in zip(ev.path.kappa, ev.path.breaks, strict=False)
                )
                + f" (the last continuing), from {fmt.point(ev.states, ev.path.x0, 4)}",
            ),
            ("wall time", f"{ev.wall_seconds:g} s"),
        )


@dataclass(frozen=True)
class EvaluationRow:
    """A table row: one controller under one curvature mode (``first``: the controller's first
    row, which carries its per-controller columns over ``span`` rows)."""

    controller: ControllerResult
    scenario: Scenario
    first: bool
    span: int

    @staticmethod
    def share(count: int, n: int, share: float, lo: float, hi: float) -> str:
        return f"{count:,}/{n:,} = {fmt.pct(share)} [{fmt.pct(lo)}, {fmt.pct(hi)}]"

    @property
    def escaped(self) -> str:
        r = self.scenario.escaped
        return self.share(r.count, r.n, r.share, r.ci_low, r.ci_high)

    @property
    def unsafe(self) -> str:
        r = self.scenario.unsafe
        return self.share(r.count, r.n, r.share, r.ci_low, r.ci_high)

    @property
    def left_domain(self) -> str:
        r = self.scenario.left_domain
        return self.share(r.count, r.n, r.share, r.ci_low, r.ci_high)

    @property
    def kappa(self) -> str:
        return MODE_TEXT[self.scenario.kappa]

    @property
    def tracking(self) -> tuple[str, str, str]:
        t = self.controller.tracking
        return (
            f"{fmt.num(t.mean_abs_d_e, 3)} / {fmt.num(t.max_abs_d_e, 3)} m",
            f"{fmt.num(t.mean_abs_theta_e, 3)} / {fmt.num(t.max_abs_theta_e, 3)} rad",
            f"{fmt.num(t.mean_abs_dv, 3)} / {fmt.num(t.max_abs_dv, 3)} m/s",
        )

    @property
    def tracking_failed(self) -> bool:
        return self.controller.tracking.failed

    @property
    def solve(self) -> str:
        s = self.controller.solve_times
        return f"{fmt.num(1e3 * s.median, 3)} / {fmt.num(1e3 * s.p95, 3)} ms"

    @property
    def failures(self) -> str:
        s = self.controller.solve_times
        return f"{s.failures:,} of {s.calls:,}"


def evaluation_view(data: bytes) -> EvaluationView:
    """The report's view of evaluation-file bytes; :class:`InputError` (one line, naming the
    field) for anything malformed, non-finite, oversized or of another schema version."""
    if len(data) > MAX_EVALUATION_BYTES:
        raise InputError(
            f"the evaluation file is {len(data):,} bytes (limit {MAX_EVALUATION_BYTES:,})",
            field="evaluation",
        )
    obj = parse_json(data, what="evaluation")
    version = obj.get("schema_version") if isinstance(obj, dict) else None
    if isinstance(version, str) and version != EVALUATION_VERSION:
        raise InputError(
            f"unsupported schema_version {version[:80]!r} (this abfcert reads "
            f"{EVALUATION_VERSION!r})",
            field="evaluation.schema_version",
        )
    return EvaluationView(validate(Evaluation, obj, what="evaluation"))


def read_evaluation(path: str) -> EvaluationView:
    """:func:`evaluation_view` of a file (read with the size limit)."""
    return evaluation_view(read_bytes(path, what="evaluation", limit=MAX_EVALUATION_BYTES))


def check_evaluation_matches(pred: Predicate, view: EvaluationView) -> None:
    """Refuse an evaluation of another candidate, or over other barrier dimensions."""
    ev = view.evaluation
    if ev.candidate_sha256 != pred.candidate.sha256:
        raise InputError(
            f"the evaluation is of another candidate (it records sha256 {ev.candidate_sha256}, "
            f"the certificate covers {pred.candidate.sha256})",
            field="evaluation",
        )
    if list(ev.barrier_dims) != list(pred.grid.dims):
        raise InputError(
            f"the evaluation's barrier dimensions {ev.barrier_dims} differ from the "
            f"certificate's {list(pred.grid.dims)}",
            field="evaluation",
        )


# ---------------------------------------------------------------------------- figures


def escape_figure(view: EvaluationView) -> Figure:
    """Escape shares per controller and curvature mode with their Wilson 95 % intervals."""
    ev = view.evaluation
    names = [c.name for c in ev.controllers]
    modes = [
        m
        for m in ("random", "worst")
        if any(s.kappa == m for c in ev.controllers for s in c.scenarios)
    ]
    width = 0.8 / max(1, len(modes))
    with styled():
        fig = new_figure(max(6.0, 1.1 * len(names) + 3.2), 4.0, right=1.9)
        ax = fig.add_subplot(1, 1, 1)
        for j, mode in enumerate(modes):
            xs, shares, lo, hi = [], [], [], []
            for i, c in enumerate(ev.controllers):
                s = next((s for s in c.scenarios if s.kappa == mode), None)
                if s is None:
                    continue
                r = s.escaped
                xs.append(i + (j - (len(modes) - 1) / 2) * width)
                shares.append(100 * r.share)
                lo.append(100 * max(0.0, r.share - r.ci_low))
                hi.append(100 * max(0.0, r.ci_high - r.share))
            ax.bar(
                xs,
                shares,
                width,
                yerr=[lo, hi],
                capsize=4,
                label=f"{mode} κ" if mode == "random" else "worst-case κ",
                color=["#9db9e3", "#1f4fd1"][j % 2],
                edgecolor="black",
                linewidth=0.5,
                hatch="" if mode == "worst" else "..",
                error_kw={"elinewidth": 1.0, "ecolor": "black"},
            )
        ax.set_xticks(np.arange(len(names)), [n if len(n) <= 18 else n[:17] + "…" for n in names])
        ax.set_ylabel("escaped {B ≥ 0} (% of trajectories)")
        ax.set_ylim(
            0,
            100
            * min(
                1.0,
                1.08
                * max([s.escaped.ci_high for c in ev.controllers for s in c.scenarios] + [0.05]),
            ),
        )
        ax.set_title(
            f"Escape rate from {ev.n_trajectories:,} states inside {{B ≥ 0}}, {ev.seconds:g} s"
        )
        ax.grid(axis="y", alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
        uri = to_data_uri(fig)
    return Figure(
        key="evaluation-escapes",
        title="Escape rates (simulation)",
        caption=(
            "Share of simulated trajectories that left {B ≥ 0} (or the barrier's domain), per "
            "controller, under random curvature (light, dotted) and the greedy worst-case "
            "curvature (dark); whiskers are Wilson score 95 % intervals. Simulation, not proof."
        ),
        alt="Bar chart of the escape rates of the controllers with 95 % confidence whiskers.",
        data_uri=uri,
    )


def _plane(sc: Scene, ev: Evaluation) -> Plane:
    """The plane of the first two barrier dims, the others at the evaluation's reference state
    (older files: the domain's middle)."""
    fixed = {}
    for a in range(2, len(sc.cm.dims)):
        d = sc.cm.dims[a]
        lo, hi = float(sc.cm.edges[a][0]), float(sc.cm.edges[a][-1])
        v = ev.reference[ev.states.index(d)] if ev.reference is not None else 0.5 * (lo + hi)
        fixed[a] = min(max(v, lo), hi)
    return Plane(0, 1, fixed)


def trajectories_figure(sc: Scene, view: EvaluationView) -> Figure | None:
    """Per controller, its sample trajectories over B's zero level on the (first two barrier
    dims) slice; ``None`` when the file has none or the barrier has one dimension."""
    ev = view.evaluation
    drawn = [c for c in ev.controllers if c.samples]
    if not drawn or len(sc.cm.dims) < 2:
        return None
    plane = _plane(sc, ev)
    groups: dict[str, list[np.ndarray]] = {}
    if sc.b is not None:
        n = (
            int(np.clip(4 * sc.cm.shape[0], 160, 320)),
            int(np.clip(4 * sc.cm.shape[1], 160, 320)),
        )
        groups = classified_zero_set(sample(sc.b, sc.cm, plane, n), sc.cm, plane)
    cols = min(PANEL_COLUMNS, len(drawn))
    rows = math.ceil(len(drawn) / cols)
    where = fixed_text(sc, plane)
    others: dict[str, tuple[str, str, str]] = {}
    with styled():
        fig = new_figure(4.3 * cols + 2.6, 3.9 * rows + 0.4, right=2.6, top=0.7, hspace=0.5)
        for k, c in enumerate(drawn):
            ax = fig.add_subplot(rows, cols, k + 1)
            draw_codes(ax, sc, plane, alpha=0.25)
            for name in ("unresolved", "certified", "leaking"):
                xy = nan_joined(groups.get(name, []))
                if xy.size:
                    ax.plot(xy[:, 0], xy[:, 1], zorder=4, **ZERO_STYLE[name])  # type: ignore[arg-type]
            draw_boxes(ax, sc, plane)
            colour, _, _ = controller_style(c.name, others)
            for t in c.samples or []:
                p = np.asarray(t.points, dtype=np.float64)
                ls, lw = MODE_STYLE[t.kappa]
                ax.plot(p[:, 0], p[:, 1], color=colour, linestyle=ls, linewidth=lw, zorder=5)
                ax.plot(p[0, 0], p[0, 1], "o", ms=4, mfc="white", color=colour, zorder=6)
                if t.escaped:
                    ax.plot(p[-1, 0], p[-1, 1], "x", ms=6, mew=1.4, color="black", zorder=6)
            worst = next((s for s in c.scenarios if s.kappa == "worst"), c.scenarios[0])
            name = c.name if len(c.name) <= 24 else c.name[:23] + "…"
            frame(
                ax,
                sc,
                plane,
                f"{name}: {fmt.pct(worst.escaped.share)} escape ({worst.kappa} κ)",
            )
        handles = [
            Line2D([], [], color="black", linestyle="-", label="worst-case κ"),
            Line2D([], [], color="black", linestyle="--", label="random κ"),
            Line2D([], [], marker="o", mfc="white", color="black", linestyle="none", label="start"),
            Line2D([], [], marker="x", color="black", linestyle="none", label="escaped (end)"),
        ]
        for g in ("certified", "leaking", "unresolved"):
            if groups.get(g):
                st = ZERO_STYLE[g]
                handles.append(
                    Line2D([], [], color=st["color"], linestyle=st["linestyle"], label=st["label"])  # type: ignore[arg-type]
                )
        fig.legend(handles=handles, loc="upper right", bbox_to_anchor=(0.995, 0.97), frameon=False)
        fig.suptitle(
            f"Simulated trajectories of each controller{' (slice ' + where + ')' if where else ''}"
        )
        uri = to_data_uri(fig)
    notes = []
    if len(sc.cm.dims) > 2:
        notes.append(
            "The trajectories are projected onto the first two barrier dimensions; they move in "
            "the others too, so a trajectory that escapes may seem to stay inside this slice."
        )
    return Figure(
        key="evaluation-trajectories",
        title="Simulated trajectories against the barrier",
        caption=(
            "A few of the recorded trajectories of each controller (solid: worst-case curvature, "
            "dashed: random; open circle: start; ×: a trajectory that left {B ≥ 0}), drawn "
            + (
                "over B's zero level (solid blue certified, dashed red leaking) "
                if sc.b is not None
                else "over the certificate's cell decisions (give --candidate for B's zero level) "
            )
            + (f"on the slice {where}. " if where else ". ")
            + "Simulation, not proof."
        ),
        alt="Panels of simulated trajectories per controller over the barrier's zero level set.",
        data_uri=uri,
        notes=notes,
    )


def tracking_figure(view: EvaluationView) -> Figure | None:
    """The recorded tracking traces: d_e, θ_e and v − v* over time, one line per controller."""
    ev = view.evaluation
    drawn = [c for c in ev.controllers if c.trace is not None]
    if not drawn:
        return None
    others: dict[str, tuple[str, str, str]] = {}
    with styled():
        fig = new_figure(9.6, 6.6, right=2.4, hspace=0.25)
        axes = [fig.add_subplot(3, 1, i + 1) for i in range(3)]
        for c in drawn:
            assert c.trace is not None
            colour, _, ls = controller_style(c.name, others)
            t = np.asarray(c.trace.t)
            for ax, y in zip(axes, (c.trace.d_e, c.trace.theta_e, c.trace.dv), strict=True):
                ax.plot(t, np.asarray(y), color=colour, linestyle=ls, linewidth=1.1, label=c.name)
        for ax, lab in zip(axes, ("d_e [m]", "θ_e [rad]", "v − v* [m/s]"), strict=True):
            ax.set_ylabel(lab)
            ax.grid(alpha=0.3)
            ax.axhline(0.0, color="black", linewidth=0.5)
        for ax in axes[:-1]:
            ax.tick_params(labelbottom=False)
        axes[-1].set_xlabel("t [s]")
        axes[0].set_title("Tracking on the fixed evaluation path")
        axes[0].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
        uri = to_data_uri(fig)
    return Figure(
        key="evaluation-tracking",
        title="Tracking on the evaluation path (simulation)",
        caption=(
            "The recorded tracking run of each controller on the fixed evaluation path "
            "(straight, then arcs): lateral error d_e, heading error θ_e and speed error v − v* "
            "over time (downsampled as recorded). Simulation, not proof."
        ),
        alt="Tracking errors of the controllers over time on the evaluation path.",
        data_uri=uri,
    )


__all__ = [
    "MAX_EVALUATION_BYTES",
    "SIMULATION_NOTICE",
    "EvaluationRow",
    "EvaluationView",
    "check_evaluation_matches",
    "escape_figure",
    "evaluation_view",
    "read_evaluation",
    "tracking_figure",
    "trajectories_figure",
]
