"""The sampled mode (the paper's §V-a): an *estimate*, never a proof.

For each boundary candidate cell with centre a (B bounded soundly as in interval mode):
``f̂(a) = (s′ − s)/Δt`` from a transition starting at the query a; the Jacobian column i from a
transition at ``a + δ e_i``; and over the cell ``|x − a| ≤ r``

    f_j(x) ∈ f̂_j(a) ± ( Σ_i |Ĵ_ji| r_i + L Δt + ½ K (Σ_i r_i)² + ½ K δ Σ_i r_i ),

with ``L`` the asserted bound on ‖ẍ‖ (the finite difference in time) and ``K`` on the second
derivatives of f (the linearisation and the finite-difference Jacobian), hulled over the
vertices of W. Hidden dimensions of the queries come from the nearest recorded full state
(§IV-c). As in the paper there is no refinement. The checker never runs a simulator: it writes
a :class:`QuerySet`; a driver answers with a :class:`TransitionSet`.
"""

from __future__ import annotations

import itertools
import json
import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

from abfcert.attest import write_atomic
from abfcert.check.bounds import leaf_bounds
from abfcert.check.cells import (
    CERTIFIED,
    UNDECIDED,
    ChunkResult,
    _area,
    _orientation,
    classify,
    proven_zeros,
)
from abfcert.check.grid import Grid
from abfcert.check.preconditions import check_preconditions
from abfcert.check.problem import Problem, compile_candidate
from abfcert.check.run import CheckResult, _assemble
from abfcert.check.separation import check_box
from abfcert.check.settings import Settings
from abfcert.errors import InputError
from abfcert.interval.affine import dot_lower
from abfcert.interval.rounding import F64
from abfcert.schema import certificate as cm
from abfcert.schema import load_candidate, parse_json, sha256_hex, validate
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
    cells = np.nonzero(status == CERTIFIED)[0]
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


def check_sampled(
    candidate_bytes: bytes, transitions_bytes: bytes, settings: Settings
) -> CheckResult:
    """Estimate the certificate from recorded transitions (evidence ``estimated``)."""
    t0 = time.perf_counter()
    s = replace(settings, mode="sampled")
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
    grid = Grid.build(cand.domain.lo, cand.domain.hi, cand.grid.cells)
    pre = check_preconditions(p)
    status, b_lo, b_hi = _boundary_cells(p, grid)
    cells, q_states, _, _ = _queries(p, grid, status)
    n_q = q_states.shape[0]
    verts = _vertices(p)
    n_v = verts.shape[0]
    d = len(p.dims)

    # one answer per query (the first), with its distance from the query point
    f_hat = np.full((n_q, len(p.states)), np.nan)
    start = np.full((n_q, len(p.states)), np.nan)
    dist = np.full(n_q, np.inf)
    st = np.array(ts.state, dtype=np.float64).reshape(-1, len(p.states))
    nx = np.array(ts.next_state, dtype=np.float64).reshape(-1, len(p.states))
    qi = np.array(ts.query, dtype=np.int64)
    if qi.size and (qi.min() < 0 or qi.max() >= n_q):
        raise InputError(
            "transitions.query indices out of range of the queries", field="transitions.query"
        )
    first = np.unique(qi, return_index=True)[1]
    qi, st, nx = qi[first], st[first], nx[first]
    scale = np.ones(len(p.states))
    scale[list(p.f_dims)] = p.domain_hi - p.domain_lo
    dist_q = np.abs((st - q_states[qi]) / scale).max(axis=1)
    use = dist_q <= max(sc.max_query_distance, 1e-12)
    f_hat[qi[use]] = (nx[use] - st[use]) / ts.dt
    start[qi[use]] = st[use]
    dist[qi] = dist_q

    f_hat = np.reshape(f_hat, (cells.size, d + 1, n_v, -1))
    start = np.reshape(start, (cells.size, d + 1, n_v, -1))
    dist = np.reshape(dist, (cells.size, d + 1, n_v))
    have = np.isfinite(f_hat).all(axis=(1, 2, 3))

    lo, hi = grid.boxes(cells)
    r = 0.5 * (hi - lo)
    fd = list(p.f_dims)
    centre_f = f_hat[:, 0]  # (C, V, n)
    jac = np.empty((cells.size, n_v, len(p.states), d))
    for i in range(d):
        step = start[:, i + 1, :, fd[i]] - start[:, 0, :, fd[i]]
        step = np.where(step != 0, step, np.nan)
        jac[:, :, :, i] = (f_hat[:, i + 1] - centre_f) / step[:, :, None]
    spread = np.einsum("cvji,ci->cvj", np.abs(jac), r)
    rs = r.sum(axis=1)
    bloat = (
        sc.accel_bound * sc.dt
        + 0.5 * sc.second_order_bound * rs**2
        + 0.5 * sc.second_order_bound * sc.jacobian_step * rs
    )
    with warnings.catch_warnings():  # cells without data are all-NaN; `have` excludes them
        warnings.simplefilter("ignore", RuntimeWarning)
        f_lo = np.nanmin(centre_f - spread - bloat[:, None, None], axis=1)[:, fd]
        f_hi = np.nanmax(centre_f + spread + bloat[:, None, None], axis=1)[:, fd]

    lb = leaf_bounds(p, lo, hi, tight=s.tight)
    lie = dot_lower(lb.g_lo, lb.g_hi, f_lo, f_hi)
    ok = have & np.isfinite(lie) & (lie > s.tau)

    # the per-cell arrays in the interval mode's layout
    status[cells] = np.where(ok, CERTIFIED, UNDECIDED)
    zero, pair = proven_zeros(p, lo, hi)
    dom_w = p.domain_hi - p.domain_lo
    area = _area(lb.g_lo, lb.g_hi, lo, hi, dom_w)
    n_dims = d
    result_cells = ChunkResult(
        index=np.arange(grid.n_cells, dtype=np.int64),
        status=status,
        b_index=cells.astype(np.int64),
        zero=zero,
        zero_pair=pair,
        b_lo=b_lo[cells],
        b_hi=b_hi[cells],
        lie_lo=np.where(np.isfinite(lie), lie, np.nan),
        orient=_orientation(lb.g_lo, lb.g_hi, grid.widths()),
        area_total=area,
        area_leak=np.where(ok, 0.0, area),
        leaves=np.ones(cells.size, dtype=np.int64),
        leak_lo=np.where(ok[:, None], np.nan, lo),
        leak_hi=np.where(ok[:, None], np.nan, hi),
    )
    _ = n_dims
    sep_unsafe = [
        check_box(p, grid, s, b, i, unsafe=True, status=status) for i, b in enumerate(cand.unsafe)
    ]
    sep_init = [
        check_box(p, grid, s, b, i, unsafe=False, status=status) for i, b in enumerate(cand.initial)
    ]
    from abfcert.check.cells import _enclosure

    enc_failed, enc_worst = _enclosure(p, grid, s, result_cells.index, status)
    result_cells.enclosure_failed, result_cells.enclosure_worst = enc_failed, enc_worst
    hidden_res = None
    if p.hidden:
        from abfcert.check.hidden import HiddenResult

        hidden_res = HiddenResult(False, 0, 0)  # the sampled mode cannot prove invariance
    pred = _assemble(
        cand, candidate_bytes, p, grid, s, pre, result_cells, sep_unsafe, sep_init, hidden_res
    )

    # constants against the data
    acc = np.abs(
        np.einsum(
            "cvji,cvi->cvj", np.nan_to_num(jac[:, :, fd, :]), np.nan_to_num(centre_f[:, :, fd])
        )
    ).max(initial=0.0)
    checks = [
        cm.ClaimComparison(
            name="accel_bound L vs max |J f| in the data",
            claimed=sc.accel_bound,
            derived=float(acc),
            agrees=bool(acc <= sc.accel_bound),
        ),
    ]
    sampled = cm.Sampled(
        transitions_sha256=sha256_hex(transitions_bytes),
        constants={k: float(v) for k, v in sc.model_dump().items()},
        queried_cells=int(cells.size),
        cells_without_data=int((~have).sum()),
        max_distance=float(np.nanmax(np.where(np.isfinite(dist), dist, np.nan)))
        if np.isfinite(dist).any()
        else None,
        constant_checks=checks,
    )
    wall = time.perf_counter() - t0
    pred = pred.model_copy(
        update={"sampled": sampled, "timings": cm.Timings(wall_seconds=round(wall, 3), stages={})}
    )
    statement: dict[str, object] = {
        "_type": cm.STATEMENT_TYPE,
        "subject": [{"name": cand.name, "digest": {"sha256": sha256_hex(candidate_bytes)}}],
        "predicateType": cm.PREDICATE_TYPE,
        "predicate": pred.model_dump(mode="json"),
    }
    return CheckResult(statement, pred, result_cells, p)
