"""The sampled mode (the paper's §V-a): an *estimate*, never a proof.

For each boundary candidate cell with centre a (B bounded soundly as in interval mode):
``f̂(a) = (s′ − s)/Δt`` from a transition starting at the query a; the Jacobian column i from a
transition at ``a + δ e_i``; and over the cell ``|x − a| ≤ r``

    f_j(x) ∈ f̂_j(a) ± ( Σ_i |Ĵ_ji| r_i + L Δt + ½ K (Σ_i r_i)² + ½ K δ Σ_i r_i ),

with ``L`` the asserted bound on ‖ẍ‖ (the finite difference in time) and ``K`` on the second
derivatives of f (the linearisation and the finite-difference Jacobian), hulled over the
vertices of W. Beyond the paper, ``accel_bound_per_dim`` and ``second_order_bound_per_dim``
replace L and K in component j by L_j and K_j. Hidden dimensions of the queries come from the
nearest recorded full state (§IV-c). As in the paper there is no refinement. The checker never
runs a simulator: it writes a :class:`QuerySet`; a driver answers with a :class:`TransitionSet`.
"""

from __future__ import annotations

import itertools
import json
import time
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from abfcert.attest import write_atomic
from abfcert.check import payload
from abfcert.check.bounds import gradient_bounds
from abfcert.check.cells import ChunkResult
from abfcert.check.classify import classify
from abfcert.check.enclosure import enclosure_failures
from abfcert.check.geometry import level_set_area, orientation
from abfcert.check.grid import Grid
from abfcert.check.hidden import HiddenResult
from abfcert.check.preconditions import check_preconditions
from abfcert.check.problem import Problem, compile_candidate
from abfcert.check.run import CheckResult
from abfcert.check.separation import check_box
from abfcert.check.settings import Settings
from abfcert.check.status import BOUNDARY, CERTIFIED, UNDECIDED
from abfcert.check.zeros import proven_zeros
from abfcert.errors import InputError
from abfcert.interval.affine import dot_lower
from abfcert.interval.quiet import quietly
from abfcert.interval.rounding import F64
from abfcert.schema import certificate as cm
from abfcert.schema import load_candidate, parse_json, sha256_hex, validate
from abfcert.schema.candidate import Candidate, SampledConstants
from abfcert.schema.transitions import QuerySet, TransitionSet


def _boundary_cells(p: Problem, grid: Grid) -> tuple[np.ndarray, F64, F64]:
    """Status of every cell (OUTSIDE / INSIDE / CERTIFIED = boundary candidate) and B bounds,
    by the interval mode's classification. Always with the default settings, so that the
    queries written by ``--emit-queries`` and the cells checked later are the same."""
    return classify(p, grid, Settings(mode="sampled"), np.arange(grid.n_cells, dtype=np.int64))


def _vertices(p: Problem) -> F64:
    cols = list(p.disturbance_columns)
    if not cols:
        return np.empty((1, 0))
    return np.array(list(itertools.product(*[(p.var_lo[c], p.var_hi[c]) for c in cols])))


def _hidden_values(p: Problem, centres: F64) -> F64:
    """Hidden states for each centre: those of the nearest recorded full state (§IV-c), or
    the centre of H when no full states are recorded."""
    h_cols = list(p.hidden_columns)
    mid = 0.5 * p.var_lo[h_cols] + 0.5 * p.var_hi[h_cols]
    fs = p.candidate.samples.full_states
    if not p.hidden:
        return np.empty((centres.shape[0], 0))
    if fs is None or not fs.points:
        return np.broadcast_to(mid, (centres.shape[0], mid.size)).copy()
    arr = np.array(fs.points)
    obs = arr[:, [fs.dims.index(d) for d in p.dims]]
    hid = arr[:, [fs.dims.index(h) for h in p.hidden]]
    scale = p.domain_hi - p.domain_lo
    out = np.empty((centres.shape[0], len(p.hidden)))
    for start in range(0, centres.shape[0], 2048):
        c = centres[start : start + 2048]
        d = (((c[:, None, :] - obs[None, :, :]) / scale) ** 2).sum(axis=2)
        out[start : start + 2048] = hid[np.argmin(d, axis=1)]
    return out


def _queries(p: Problem, grid: Grid, status: np.ndarray) -> tuple[np.ndarray, F64, F64, F64]:
    """Boundary cells, and per cell × (centre, +δe_i) × W vertex the full query state and w."""
    sc = p.candidate.mode.sampled
    assert sc is not None
    cells = np.nonzero(status == BOUNDARY)[0]
    lo, hi = grid.boxes(cells)
    centres = 0.5 * lo + 0.5 * hi
    hidden = _hidden_values(p, centres)
    d = len(p.dims)
    verts = _vertices(p)
    states = len(p.states)
    pts = []
    for k in range(d + 1):
        x = centres.copy()
        if k:
            x[:, k - 1] += sc.jacobian_step
        full = np.empty((cells.size, states))
        full[:, list(p.f_dims)] = x
        if p.hidden:
            full[:, list(p.f_hidden)] = hidden
        pts.append(full)
    per_cell = np.stack(pts, axis=1)  # (C, d+1, n)
    q_states = np.repeat(per_cell[:, :, None, :], verts.shape[0], axis=2).reshape(-1, states)
    q_w = np.tile(verts, (cells.size * (d + 1), 1))
    return cells, q_states, q_w, per_cell


@quietly
def emit_queries(candidate_bytes: bytes, path: Path) -> int:
    cand = load_candidate(candidate_bytes)
    if cand.mode.sampled is None:
        raise InputError(
            "the sampled mode needs its constants (mode.sampled)", field="candidate.mode.sampled"
        )
    p = compile_candidate(cand)
    grid = Grid.build(cand.domain.lo, cand.domain.hi, cand.grid.cells)
    _, q_states, q_w, _ = _queries(p, grid, _boundary_cells(p, grid)[0])
    qs = QuerySet(
        candidate_sha256=sha256_hex(candidate_bytes),
        system=cand.system.model,
        states=list(p.states),
        disturbances=[w.name for w in cand.system.disturbances],
        dt=cand.mode.sampled.dt,
        points=q_states.tolist(),
        disturbance_values=q_w.tolist() if cand.system.disturbances else None,
    )
    write_atomic(path, json.dumps(qs.model_dump(mode="json")).encode())
    return int(q_states.shape[0])


@dataclass(frozen=True)
class _Inputs:
    cand: Candidate
    constants: SampledConstants
    transitions: TransitionSet
    problem: Problem


def _load(candidate_bytes: bytes, transitions_bytes: bytes) -> _Inputs:
    """The candidate and its transitions, validated against each other."""
    cand = load_candidate(candidate_bytes)
    sc = cand.mode.sampled
    if sc is None:
        raise InputError(
            "the sampled mode needs its constants (mode.sampled)", field="candidate.mode.sampled"
        )
    if cand.condition.kind == "gamma":
        raise InputError(
            "the sampled mode estimates the boundary condition only; check the γ form in interval mode",
            field="candidate.condition",
        )
    ts = validate(
        TransitionSet, parse_json(transitions_bytes, what="transitions"), what="transitions"
    )
    p = compile_candidate(cand)
    if list(ts.states) != list(p.states):
        raise InputError(
            f"transition states {ts.states} differ from the system's {list(p.states)}",
            field="transitions.states",
        )
    if abs(ts.dt - sc.dt) > 1e-12 * sc.dt:
        raise InputError(
            f"transitions use dt = {ts.dt}, the candidate's sampled mode {sc.dt}",
            field="transitions.dt",
        )
    if ts.query is None:
        raise InputError(
            "transitions must answer the queries (give `query` indices; see --emit-queries)",
            field="transitions.query",
        )
    for name in _PER_DIM:
        per = getattr(sc, name)
        if per is not None and len(per) != len(p.dims):
            raise InputError(
                f"mode.sampled.{name} has {len(per)} values for "
                f"the {len(p.dims)} barrier dimensions {list(p.dims)}",
                field=f"candidate.mode.sampled.{name}",
            )
    return _Inputs(cand, sc, ts, p)


# optional per-dimension refinements of the paper's scalar constants, each overriding its
# scalar on the barrier's dimensions
_PER_DIM = {
    "accel_bound_per_dim": "accel_bound",
    "second_order_bound_per_dim": "second_order_bound",
}


def _per_component(inp: _Inputs, name: str) -> F64:
    """A constant for every state component: the scalar, or the per-dimension values on the
    barrier's dimensions when given."""
    p, sc = inp.problem, inp.constants
    out = np.full(len(p.states), float(getattr(sc, _PER_DIM[name])))
    per = getattr(sc, name)
    if per is not None:
        out[list(p.f_dims)] = np.array(per, dtype=float)
    return out


def _answers(inp: _Inputs, q_states: F64) -> tuple[F64, F64, F64]:
    """Per query: the finite-difference velocity ``(s′ − s)/Δt`` and start state of its first
    answer within ``max_query_distance`` (NaN otherwise), and that answer's distance."""
    p, ts, sc = inp.problem, inp.transitions, inp.constants
    n_q, n_s = q_states.shape[0], len(p.states)
    f_hat = np.full((n_q, n_s), np.nan)
    start = np.full((n_q, n_s), np.nan)
    dist = np.full(n_q, np.inf)
    st = np.array(ts.state, dtype=np.float64).reshape(-1, n_s)
    nx = np.array(ts.next_state, dtype=np.float64).reshape(-1, n_s)
    qi = np.array(ts.query, dtype=np.int64)
    if qi.size and (qi.min() < 0 or qi.max() >= n_q):
        raise InputError(
            "transitions.query indices out of range of the queries", field="transitions.query"
        )
    first = np.unique(qi, return_index=True)[1]
    qi, st, nx = qi[first], st[first], nx[first]
    scale = np.ones(n_s)
    scale[list(p.f_dims)] = p.domain_hi - p.domain_lo
    dist_q = np.abs((st - q_states[qi]) / scale).max(axis=1)
    use = dist_q <= max(sc.max_query_distance, 1e-12)
    f_hat[qi[use]] = (nx[use] - st[use]) / ts.dt
    start[qi[use]] = st[use]
    dist[qi] = dist_q
    return f_hat, start, dist


@dataclass(frozen=True)
class _Estimate:
    """Per cell: the estimated enclosure of f over the domain dims, whether every query had
    data, and the finite-difference Jacobian and centre velocities (for the constant checks)."""

    f_lo: F64
    f_hi: F64
    have: np.ndarray
    jac: F64
    centre_f: F64


def _estimate_f(inp: _Inputs, lo: F64, hi: F64, f_hat: F64, start: F64, n_v: int) -> _Estimate:
    """f over each cell from its centre and Jacobian transitions (module doc), hulled over the
    vertices of W."""
    p, sc = inp.problem, inp.constants
    n, d = lo.shape
    f_hat = np.reshape(f_hat, (n, d + 1, n_v, -1))
    start = np.reshape(start, (n, d + 1, n_v, -1))
    have = np.asarray(np.isfinite(f_hat).all(axis=(1, 2, 3)))
    r = 0.5 * (hi - lo)
    fd = list(p.f_dims)
    centre_f = f_hat[:, 0]  # (C, V, n)
    jac = np.empty((n, n_v, len(p.states), d))
    for i in range(d):
        step = start[:, i + 1, :, fd[i]] - start[:, 0, :, fd[i]]
        step = np.where(step != 0, step, np.nan)
        jac[:, :, :, i] = (f_hat[:, i + 1] - centre_f) / step[:, :, None]
    spread = np.einsum("cvji,ci->cvj", np.abs(jac), r)
    rs = r.sum(axis=1)
    half_k = 0.5 * _per_component(inp, "second_order_bound_per_dim")
    # per cell and component (C, n): L_j Δt + ½K_j(Σr)² + ½K_j δ Σr, summed in that order
    # (with one K every product is the scalar formula's, bit for bit)
    bloat = (
        (_per_component(inp, "accel_bound_per_dim") * sc.dt)[None, :]
        + half_k[None, :] * (rs**2)[:, None]
        + (half_k * sc.jacobian_step)[None, :] * rs[:, None]
    )
    with warnings.catch_warnings():  # cells without data are all-NaN; `have` excludes them
        warnings.simplefilter("ignore", RuntimeWarning)
        f_lo = np.nanmin(centre_f - spread - bloat[:, None, :], axis=1)[:, fd]
        f_hi = np.nanmax(centre_f + spread + bloat[:, None, :], axis=1)[:, fd]
    return _Estimate(f_lo, f_hi, have, jac, centre_f)


def _sampled_record(
    inp: _Inputs, transitions_bytes: bytes, est: _Estimate, n_cells: int, dist: F64
) -> cm.Sampled:
    """The constants, the data's coverage, and the constants compared with the data."""
    sc, p = inp.constants, inp.problem
    fd = list(p.f_dims)
    jf = np.abs(
        np.einsum(
            "cvji,cvi->cvj",
            np.nan_to_num(est.jac[:, :, fd, :]),
            np.nan_to_num(est.centre_f[:, :, fd]),
        )
    )
    # J's columns are over the observed dimensions only: with hidden states the part of ẍ
    # that their rates drive (e.g. ṙ in θ̈_e) is not in J f, so the comparison can only
    # catch an L that is too small for the observed part
    caveat = ""
    if p.hidden:
        caveat = " (observed part only: the hidden states' rates are not in J, so this cannot show L is large enough)"
    if sc.accel_bound_per_dim is None:
        acc = jf.max(initial=0.0)
        claims = [("accel_bound L vs max |J f| in the data", sc.accel_bound, float(acc))]
    else:
        per = jf.max(axis=(0, 1), initial=0.0)
        claims = [
            (f"accel_bound_per_dim L[{d}] vs max |(J f)_{d}| in the data", lj, float(per[j]))
            for j, (d, lj) in enumerate(zip(p.dims, sc.accel_bound_per_dim, strict=True))
        ]
    checks = [
        cm.ClaimComparison(name=n + caveat, claimed=c, derived=d, agrees=bool(d <= c))
        for n, c, d in claims
    ]
    constants = {k: float(v) for k, v in sc.model_dump(exclude=set(_PER_DIM)).items()}
    for name in _PER_DIM:
        if (per := getattr(sc, name)) is not None:  # its length was checked on loading
            constants.update({f"{name}[{d}]": float(v) for d, v in zip(p.dims, per, strict=True)})
    finite = np.isfinite(dist)
    return cm.Sampled(
        transitions_sha256=sha256_hex(transitions_bytes),
        constants=constants,
        queried_cells=n_cells,
        cells_without_data=int((~est.have).sum()),
        max_distance=float(np.nanmax(np.where(finite, dist, np.nan))) if finite.any() else None,
        constant_checks=checks,
    )


@quietly
def check_sampled(
    candidate_bytes: bytes, transitions_bytes: bytes, settings: Settings
) -> CheckResult:
    """Estimate the certificate from recorded transitions (evidence ``estimated``)."""
    t0 = time.perf_counter()
    s = replace(settings, mode="sampled")
    inp = _load(candidate_bytes, transitions_bytes)
    cand, p = inp.cand, inp.problem
    grid = Grid.build(cand.domain.lo, cand.domain.hi, cand.grid.cells)
    pre = check_preconditions(p)
    status, b_lo, b_hi = _boundary_cells(p, grid)
    cells, q_states, _, _ = _queries(p, grid, status)
    f_hat, start, dist = _answers(inp, q_states)
    lo, hi = grid.boxes(cells)
    n_v = _vertices(p).shape[0]
    est = _estimate_f(inp, lo, hi, f_hat, start, n_v)

    g_lo, g_hi = gradient_bounds(p, lo, hi, tight=s.tight)
    lie = dot_lower(g_lo, g_hi, est.f_lo, est.f_hi)
    ok = est.have & np.isfinite(lie) & (lie > s.tau)
    status[cells] = np.where(ok, CERTIFIED, UNDECIDED)

    # the per-cell arrays in the interval mode's layout (no refinement: one leaf per cell)
    zero, pair = proven_zeros(p, lo, hi)
    area = level_set_area(g_lo, g_hi, lo, hi, p.domain_hi - p.domain_lo)
    index = np.arange(grid.n_cells, dtype=np.int64)
    enc_failed, enc_worst, enc_proven, enc_leaves = enclosure_failures(p, grid, s, index, status)
    result_cells = ChunkResult(
        index=index,
        status=status,
        b_index=cells.astype(np.int64),
        zero=zero,
        zero_pair=pair,
        b_lo=b_lo[cells],
        b_hi=b_hi[cells],
        lie_lo=np.where(np.isfinite(lie), lie, np.nan),
        orient=orientation(g_lo, g_hi, grid.widths()),
        area_total=area,
        area_leak=np.where(ok, 0.0, area),
        leaves=np.ones(cells.size, dtype=np.int64),
        leak_lo=np.where(ok[:, None], np.nan, lo),
        leak_hi=np.where(ok[:, None], np.nan, hi),
        enclosure_failed=enc_failed,
        enclosure_worst=enc_worst,
        enclosure_proven=enc_proven,
        enclosure_leaves=enc_leaves,
        depth=np.zeros(cells.size, dtype=np.int16),
        exhausted=np.zeros(cells.size, dtype=bool),
    )
    unsafe = [
        check_box(p, grid, s, b, i, unsafe=True, status=status) for i, b in enumerate(cand.unsafe)
    ]
    initial = [
        check_box(p, grid, s, b, i, unsafe=False, status=status) for i, b in enumerate(cand.initial)
    ]
    # the sampled mode cannot prove hidden-state invariance
    hidden = HiddenResult(False, 0, 0) if p.hidden else None
    outcome = payload.Outcome(
        cand, candidate_bytes, p, grid, s, pre, result_cells, unsafe, initial, hidden
    )
    pred = payload.predicate(outcome).model_copy(
        update={
            "sampled": _sampled_record(inp, transitions_bytes, est, int(cells.size), dist),
            "timings": payload.recorded_timings(
                cm.Timings(wall_seconds=round(time.perf_counter() - t0, 3), stages={})
            ),
        }
    )
    return CheckResult(payload.statement(cand, candidate_bytes, pred), pred, result_cells, p)
