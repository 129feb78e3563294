"""The driver for candidates whose plant is given by equations (built-in or custom models).

Each query is placed exactly: from the query state x and disturbance w, the closed loop runs
one step of length Δt with the control ``u = sat_U(g(x))`` held over the step (as the
environments act), integrated by RK4 with ``substeps`` sub-steps. The answers are a
:class:`TransitionSet` with ``exact = True`` and the query indices filled in.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from abfcert.attest import write_atomic
from abfcert.check.problem import compile_candidate
from abfcert.errors import InputError
from abfcert.interval.quiet import quietly
from abfcert.schema import load_candidate, parse_json, sha256_hex, validate
from abfcert.schema.transitions import QuerySet, TransitionSet
from abfcert.systems.simulate import rk4_step

Control = Callable[[np.ndarray, np.ndarray], np.ndarray]


@quietly
def answer(
    candidate_bytes: bytes,
    queries_bytes: bytes,
    *,
    substeps: int = 10,
    control: Control | None = None,
    source: str | None = None,
) -> TransitionSet:
    """``control(x, w)`` (rows of full states and of disturbance values → controls) replaces
    the candidate's own controller: the driver of a controller the candidate declares external
    (``source`` then names it in the transitions)."""
    cand = load_candidate(candidate_bytes)
    if cand.controller.kind == "external" and control is None:
        raise InputError(
            f"the candidate's controller {cand.controller.name!r} is external: the equations "
            "driver cannot run it (answer with the driver that runs it, e.g. abfcert drive on "
            "an mpc candidate with the learn extra installed)",
            field="candidate.controller",
        )
    qs = validate(QuerySet, parse_json(queries_bytes, what="queries"), what="queries")
    if qs.candidate_sha256 != sha256_hex(candidate_bytes):
        raise InputError(
            "the queries were written for another candidate (sha256 differs)",
            field="queries.candidate_sha256",
        )
    p = compile_candidate(cand)
    x = np.array(qs.points, dtype=np.float64).reshape(-1, len(p.states))
    dist_names = [w.name for w in cand.system.disturbances]
    if qs.disturbances != dist_names:
        raise InputError(
            f"query disturbances {qs.disturbances} differ from {dist_names}",
            field="queries.disturbances",
        )
    w = (
        np.array(qs.disturbance_values, dtype=np.float64)
        if qs.disturbance_values is not None
        else np.empty((x.shape[0], 0))
    )
    var = np.empty((x.shape[0], len(p.variables)))
    var[:, : len(p.states)] = x
    for j, c in enumerate(p.disturbance_columns):
        var[:, c] = w[:, j]
    sig_cols = [
        i for i in range(len(p.variables)) if i >= len(p.states) and i not in p.disturbance_columns
    ]
    var[:, sig_cols] = 0.5 * p.var_lo[sig_cols] + 0.5 * p.var_hi[sig_cols]
    raw = p.policy.points(var) if control is None else control(x, w)
    u = np.clip(raw, p.control_lo, p.control_hi)

    def f(xx: np.ndarray, uu: np.ndarray, ww: np.ndarray) -> np.ndarray:
        args = [xx[:, i] for i in range(xx.shape[1])] + [uu[:, j] for j in range(uu.shape[1])]
        args += [ww[:, j] for j in range(ww.shape[1])]
        return np.stack(p.f.evaluate_point(args), axis=1)

    h = qs.dt / substeps
    y = x.copy()
    for _ in range(substeps):
        y = rk4_step(f, y, u, w, h)
    return TransitionSet(
        system=qs.system,
        source=f"abfcert driver (equations, RK4 × {substeps}, control held over dt)"
        + (f"; controller: {source}" if source else ""),
        states=list(qs.states),
        dt=qs.dt,
        state=x.tolist(),
        next_state=y.tolist(),
        disturbances=list(qs.disturbances),
        disturbance_values=w.tolist() if qs.disturbances else None,
        query=list(range(x.shape[0])),
        exact=True,
    )


def answer_file(
    candidate: Path,
    queries: Path,
    out: Path,
    *,
    substeps: int = 10,
    control: Control | None = None,
    source: str | None = None,
) -> int:
    """Answer ``queries`` into ``out`` (``control``: the actions of an external controller)."""
    from abfcert.schema import read_bytes

    ts = answer(
        read_bytes(candidate, what="candidate"),
        read_bytes(queries, what="queries"),
        substeps=substeps,
        control=control,
        source=source,
    )
    write_atomic(out, json.dumps(ts.model_dump(mode="json")).encode())
    return len(ts.state)
