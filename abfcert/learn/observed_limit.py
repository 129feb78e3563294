"""How much of a barrier over the observed errors *any* sound check can certify when the hidden
states range over a box — a limit of the problem, not of a candidate or of the checker.

The interval mode under partial observation certifies a zero o of B only if

    ∇B(o) · f_o(o, h, w) > τ    for every h ∈ H and every w ∈ W,

with f_o the observed rows of f. When f_o reads no control (ḋ_e = v_x sin θ_e + v_y cos θ_e and
θ̇_e = r − κ(v_x cos θ_e − v_y sin θ_e)/(1 − κ d_e) do not), the policy has no say: the gradients
that can pass at o form the open cone ``{g : g·f > 0 ∀ f ∈ F(o)}``, ``F(o) = f_o(o, H, W)``.
This module takes F(o) at the vertices of H × W — genuine members of F(o), so every gradient
it rules out is truly ruled out, and every bound below is an upper bound.

**The lemma (dynamic bicycle).** Let H contain r = ±r₀ (r₀ > 0) at some (v_x, v_y), and let
every v_x in H be positive. In a row θ_e > atan(−v_y,lo / v_x,lo) every h ∈ H gives ḋ_e > 0, and
κ = 0 gives θ̇_e = ±r₀; so g·f > 0 needs g_d ḋ_e > r₀|g_θ| ≥ 0, hence g_d > 0. A zero of B on the
right of {B ≥ 0} along its level line (an *exit*: B ≥ 0 to its left, < 0 to its right, so
∂B/∂d_e ≤ 0) can therefore never be certified there, by any barrier, at any refinement depth;
below θ_e < −atan(v_y,hi / v_x,lo) the same holds for *entries*, and in the band between, for
both. Every level line through {B ≥ 0} has as many entries as exits, so outside the band at most
half of the boundary's crossings of each level are certifiable.

**From crossings to cells.** A certifiable crossing has ∇B in the cone, so the zero set there is
a graph d_e = φ(θ_e) with |φ′| ≤ ρ(θ_e), the cone's widest slope; in one row of cells it touches
at most ⌈ρ Δθ/Δd⌉ + 1 cells, while a crossing that cannot be certified costs at least one cell.
For a {B ≥ 0} that meets every level line in one interval (*row-convex*, as every candidate we
have trained), the certified share of the boundary cells is at most
``Σ good_r / (Σ good_r + Σ bad_r)`` over the rows it spans (:func:`share_bound`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import numpy.typing as npt

from abfcert.systems.language import symbol
from abfcert.systems.models import ModelSpec
from abfcert.systems.simulate import rhs

F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class RowLimit:
    """What one row of cells (θ ∈ [lo, hi]) allows, over every d_e sampled."""

    lo: float
    hi: float
    exits: bool  # some exit (∂B/∂d ≤ 0) in the row can meet the condition
    entries: bool  # some entry (∂B/∂d ≥ 0) can
    slope: float  # widest |dd/dθ| of a certifiable zero set in the row (m/rad); 0 if none
    good_cells: int  # most cells one certifiable crossing touches in the row

    @property
    def bad_crossings(self) -> int:
        return int(not self.exits) + int(not self.entries)


def admissible_arc(f: F64) -> tuple[float, float] | None:
    """The open arc (a, b) of directions φ with (cos φ, sin φ)·f_k > 0 for every row f_k of
    ``f`` (k × 2), or None when no direction passes (some f_k = 0, or the f_k do not lie in
    an open half-plane). a < b, b − a ≤ π, angles unwrapped about the f_k's mean direction."""
    if np.any(np.hypot(f[:, 0], f[:, 1]) == 0):
        return None
    ang = np.sort(np.arctan2(f[:, 1], f[:, 0]))
    gaps = np.diff(np.concatenate([ang, ang[:1] + 2 * math.pi]))
    k = int(np.argmax(gaps))
    if gaps[k] <= math.pi:
        return None
    # the f_k fill the arc from the far side of the widest gap round to its near side
    start = float(ang[(k + 1) % ang.size])
    end = float(ang[k]) + (2 * math.pi if k + 1 < ang.size else 0.0)
    return end - math.pi / 2, start + math.pi / 2


def _arc_allows(arc: tuple[float, float] | None, sign: int) -> bool:
    """Whether the open arc holds a direction with sign·cos φ ≥ 0 (sign +1: g_d ≥ 0), i.e.
    whether it does not lie inside the open half-circle where sign·cos φ < 0."""
    if arc is None:
        return False
    a, b = arc
    forbidden_from = math.pi / 2 if sign > 0 else -math.pi / 2
    m = (a - forbidden_from) % (2 * math.pi)
    return m + (b - a) > math.pi


def _arc_slope(arc: tuple[float, float] | None) -> float:
    """The widest |tan φ| over the arc: |dd/dθ| of a zero set whose gradient points at φ."""
    if arc is None:
        return 0.0
    a, b = arc
    for k in range(math.floor(a / math.pi - 0.5), math.ceil(b / math.pi - 0.5) + 1):
        if a < (k + 0.5) * math.pi < b:
            return math.inf  # the arc contains g_d = 0: the zero set may run along d_e
    return max(abs(math.tan(a)), abs(math.tan(b)))


def _floats(v: Sequence[float]) -> tuple[float, ...]:
    return tuple(float(x) for x in v)


@dataclass(frozen=True)
class ObservedFlow:
    """The observed rows of f at the vertices of H × W (genuine members of F(o)), for a model
    whose observed rows read no control (checked once, at construction)."""

    model: ModelSpec
    obs: tuple[int, int]
    hidden_lo: tuple[float, ...]
    hidden_hi: tuple[float, ...]
    w_lo: tuple[float, ...]
    w_hi: tuple[float, ...]

    def __post_init__(self) -> None:
        exprs = self.model.substituted_exprs()
        controls = {symbol(c) for c in self.model.controls}
        for i in self.obs:
            if exprs[i].free_symbols & controls:
                raise ValueError(
                    f"ḋ of {self.model.states[i]} reads a control: the policy shapes the "
                    "observed flow and this limit does not apply"
                )

    @staticmethod
    def of(
        model: ModelSpec,
        obs: tuple[int, int],
        hidden_lo: Sequence[float],
        hidden_hi: Sequence[float],
        w_lo: Sequence[float],
        w_hi: Sequence[float],
    ) -> ObservedFlow:
        return ObservedFlow(
            model, obs, _floats(hidden_lo), _floats(hidden_hi), _floats(w_lo), _floats(w_hi)
        )

    def images(self, points: F64) -> F64:
        """f_o at every observed point (N × 2) for every vertex of H × W: shape (N, V, 2)."""
        n_states = len(self.model.states)
        hidden = [i for i in range(n_states) if i not in self.obs]
        corners = itertools.product(
            *zip(self.hidden_lo, self.hidden_hi, strict=True),
            *zip(self.w_lo, self.w_hi, strict=True),
        )
        hv = np.array(list(corners))
        n, v = points.shape[0], hv.shape[0]
        x = np.zeros((n * v, n_states))
        x[:, list(self.obs)] = np.repeat(points, v, axis=0)
        x[:, hidden] = np.tile(hv[:, : len(hidden)], (n, 1))
        w = np.tile(hv[:, len(hidden) :], (n, 1))
        u = np.zeros((1, len(self.model.controls)))  # read by no observed row
        f = self._rhs(x, u, w)[:, list(self.obs)]
        return f.reshape(n, v, len(self.obs))

    @cached_property
    def _rhs(self) -> Callable[[F64, F64, F64], F64]:
        return rhs(self.model)


def row_limits(
    flow: ObservedFlow,
    edges: tuple[F64, F64],
    per_row: int = 9,
    d_samples: int = 25,
) -> list[RowLimit]:
    """:class:`RowLimit` of every θ-row of the grid with the given (d_e, θ_e) edges, from
    ``per_row`` θ samples and ``d_samples`` d_e samples per row (endpoints included)."""
    d_edges, t_edges = edges
    dd = float(d_edges[1] - d_edges[0])
    ds = np.linspace(d_edges[0], d_edges[-1], d_samples)
    out = []
    for lo, hi in itertools.pairwise(t_edges):
        ts = np.linspace(lo, hi, per_row)
        pts = np.array([(d, t) for t in ts for d in ds])
        f = flow.images(pts)
        arcs = [admissible_arc(f[k]) for k in range(pts.shape[0])]
        slope = max(_arc_slope(a) for a in arcs)
        good = 0 if slope == 0 else _cells_touched(slope * float(hi - lo) / dd)
        out.append(
            RowLimit(
                lo=float(lo),
                hi=float(hi),
                exits=any(_arc_allows(a, -1) for a in arcs),
                entries=any(_arc_allows(a, +1) for a in arcs),
                slope=slope,
                good_cells=good,
            )
        )
    return out


def _cells_touched(width_in_cells: float) -> int:
    """Most grid columns a d_e-interval of that width (in cells) can touch."""
    if not math.isfinite(width_in_cells):
        return 10**9
    return math.ceil(width_in_cells) + 1


def share_bound(rows: Sequence[RowLimit], span: tuple[float, float]) -> float:
    """Upper bound on the certified share of the boundary cells of a row-convex {B ≥ 0} whose
    θ_e-extent is ``span`` (every row meeting it counted): Σ good / (Σ good + Σ bad)."""
    sel = [r for r in rows if r.hi > span[0] and r.lo < span[1]]
    good = sum(r.good_cells * (int(r.exits) + int(r.entries)) for r in sel)
    bad = sum(r.bad_crossings for r in sel)
    return good / (good + bad) if good + bad else 0.0


def best_share_bound(
    rows: Sequence[RowLimit], must: tuple[float, float]
) -> tuple[float, tuple[float, float]]:
    """The largest :func:`share_bound` over every θ-span that contains ``must`` (the initial
    set's θ-range, which {B ≥ 0} contains), and that span."""
    best, arg = 0.0, must
    starts = [r.lo for r in rows if r.lo <= must[0]]
    ends = [r.hi for r in rows if r.hi >= must[1]]
    for a in starts:
        for b in ends:
            s = share_bound(rows, (a, b))
            if s > best:
                best, arg = s, (a, b)
    return best, arg


@dataclass(frozen=True)
class ZeroScan:
    """The zero set of one candidate against the cone, level line by level line (float64: an
    estimate of where the candidate's own shape allows certification, not a proof)."""

    cells: npt.NDArray[np.int64]  # (d-index, θ-index) of every cell a sampled zero lies in
    admissible: npt.NDArray[np.bool_]  # per cell: every sampled zero there has ∇B in the cone
    exit_cells: npt.NDArray[np.int64]  # cells of the rightmost zero of rows whose exits fail
    entry_cells: npt.NDArray[np.int64]  # cells of the leftmost zero of rows whose entries fail

    @property
    def admissible_share(self) -> float:
        return float(self.admissible.mean()) if self.admissible.size else 0.0


def scan_zeros(
    value: Callable[[F64], F64],
    gradient: Callable[[F64], F64],
    flow: ObservedFlow,
    d_edges: F64,
    rows: Sequence[RowLimit],
    lines_per_row: int = 3,
    d_samples: int = 6001,
) -> ZeroScan:
    """Scan B along ``lines_per_row`` level lines of every row: each sign change of B along
    d_e (on ``d_samples`` points, refined by one secant step) is a zero; its ∇B is tested
    against the cone at that point. ``value``/``gradient`` take points (N × 2)."""
    ds = np.linspace(d_edges[0], d_edges[-1], d_samples)
    bad: dict[tuple[int, int], bool] = {}
    exits: list[tuple[int, int]] = []
    entries: list[tuple[int, int]] = []
    for j, row in enumerate(rows):
        for t in np.linspace(row.lo, row.hi, lines_per_row + 2)[1:-1]:
            b = value(np.stack([ds, np.full_like(ds, t)], axis=1)).ravel()
            k = np.nonzero(np.sign(b[:-1]) != np.sign(b[1:]))[0]
            if k.size == 0:
                continue
            d0 = ds[k] - b[k] * (ds[k + 1] - ds[k]) / (b[k + 1] - b[k])
            pts = np.stack([d0, np.full_like(d0, t)], axis=1)
            g = gradient(pts)
            f = flow.images(pts)
            i_d = np.clip(np.searchsorted(d_edges, d0, side="right") - 1, 0, len(d_edges) - 2)
            for n in range(pts.shape[0]):
                ok = bool(np.all(f[n] @ g[n] > 0))
                key = (int(i_d[n]), j)
                bad[key] = bad.get(key, False) or not ok
            if not row.exits:
                exits.append((int(i_d[-1]), j))
            if not row.entries:
                entries.append((int(i_d[0]), j))
    keys = sorted(bad)
    return ZeroScan(
        cells=np.array(keys, dtype=np.int64).reshape(-1, 2),
        admissible=np.array([not bad[k] for k in keys], dtype=bool),
        exit_cells=np.array(exits, dtype=np.int64).reshape(-1, 2),
        entry_cells=np.array(entries, dtype=np.int64).reshape(-1, 2),
    )
