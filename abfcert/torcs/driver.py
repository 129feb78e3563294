"""Answer the checker's ``--emit-queries`` file with TORCS transitions.

- ``grid`` (the paper's setting, TORCS cannot be reset at will): each query is answered with
  the recorded transition whose start (state and, if queried, curvature) is nearest in the
  normalised metric ``Σ ((x_i - q_i) / s_i)²`` (``s`` the policy observation's scales, 0.02
  for curvatures); ``exact`` is false and ``state`` is the recorded state, so the checker
  sees how far the data is.
- ``local`` (recorded data, no reset): an affine fit of the nearest recorded transitions,
  evaluated at the query (:func:`answer_local`).
- ``state`` (beyond the paper): TORCS is placed at each queried state (unqueried path states:
  ``d_e = θ_e = v_y = r = 0``, ``v_x`` = 20 m/s) at a place on the track whose curvature is
  nearest the queried one (or, without curvature in the query, at one of ``locations``
  places spread along the track); the policy drives for ``dt`` and ``exact`` is true. The
  curvature cannot be set, only chosen among the track's: ``disturbance_values`` records what
  the track had. ``state`` holds the simulator's read-back of the placed state: TORCS stores
  the pose in float32, so it equals the query to float32 precision, not bit for bit. The
  simulator's other hidden state (road-wheel angle, suspension, tyre temperatures) is that of
  the settled start, with the wheels spinning at ground speed.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from abfcert.errors import InputError
from abfcert.schema.transitions import QuerySet, TransitionSet
from abfcert.torcs import protocol as P
from abfcert.torcs.bridge import Pose, Session, Timeouts
from abfcert.torcs.errors import TorcsError
from abfcert.torcs.evaluate import policy_actor
from abfcert.torcs.observe import FINE_DT, OBSERVATION, PATH_STATES, TARGET_SPEED, commands
from abfcert.torcs.policy import MlpPolicy, load
from abfcert.torcs.race import Race

S = P.S
PERIOD = 0.02
DEFAULTS = {"d_e": 0.0, "theta_e": 0.0, "v_x": TARGET_SPEED, "v_y": 0.0, "r": 0.0}
SCALES = {n: c for n, _, c in OBSERVATION}
KAPPA_SCALE = 0.02
CHUNK = 512


def one_physics_step(dt: float) -> bool:
    """Whether ``dt`` is one 2 ms physics step (answered after the first of a period's ten)."""
    return abs(dt - FINE_DT) <= 1e-12


def periods(dt: float) -> int:
    """Control periods in ``dt``; refuses a ``dt`` that is not a multiple of 20 ms (or the
    2 ms of one physics step, answered from the first period: see :func:`answer_state`)."""
    if one_physics_step(dt):
        return 1
    k = round(dt / PERIOD)
    if k < 1 or abs(k * PERIOD - dt) > 1e-9:
        raise InputError(f"TORCS steps are 20 ms; dt = {dt} s is not a multiple", field="dt")
    return k


def _columns(query: QuerySet) -> list[str]:
    unknown = [s for s in query.states if s not in PATH_STATES]
    if unknown:
        raise InputError(
            f"TORCS provides the path states {PATH_STATES}, not {unknown}", field="states"
        )
    return list(query.states)


def nearest(points: np.ndarray, data: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Index of the nearest row of ``data`` for each row of ``points`` (scaled L2)."""
    d = data / scale
    dn = (d * d).sum(axis=1)
    out = np.empty(len(points), dtype=np.int64)
    for i in range(0, len(points), CHUNK):
        q = points[i : i + CHUNK] / scale
        dist = dn[None, :] - 2.0 * q @ d.T
        out[i : i + CHUNK] = np.argmin(dist, axis=1)
    return out


CURVATURES = ("kappa", "kappa_5", "kappa_10", "kappa_20", "kappa_40")
"""Disturbances TORCS can report (centre-line curvature here and ahead)."""


def _disturbances(query: QuerySet) -> list[str]:
    unknown = [w for w in query.disturbances if w not in CURVATURES]
    if unknown:
        raise InputError(
            f"TORCS can report the disturbances {CURVATURES}, not {unknown}", field="disturbances"
        )
    return list(query.disturbances)


def answer_grid(query: QuerySet, recorded: TransitionSet) -> TransitionSet:
    cols = _columns(query)
    dist_cols = _disturbances(query)
    missing = [c for c in cols if c not in recorded.states]
    missing += [w for w in dist_cols if w not in recorded.disturbances]
    if missing:
        raise InputError(f"the recorded data has no column {missing}", field="recorded.states")
    if abs(recorded.dt - query.dt) > 1e-12:
        raise InputError(
            f"recorded dt {recorded.dt} s differs from the queries' {query.dt} s", field="dt"
        )
    if not recorded.state:
        raise InputError("the recorded data is empty", field="recorded")
    pick = [recorded.states.index(c) for c in cols]
    x0 = np.asarray(recorded.state)[:, pick]
    x1 = np.asarray(recorded.next_state)[:, pick]
    q = np.asarray(query.points, dtype=np.float64).reshape(-1, len(cols))
    scale = [SCALES[c] for c in cols]
    key, want = x0, q
    w0 = np.empty((len(x0), 0))
    if dist_cols:
        assert recorded.disturbance_values is not None and query.disturbance_values is not None
        w0 = np.asarray(recorded.disturbance_values)[
            :, [recorded.disturbances.index(w) for w in dist_cols]
        ]
        key = np.hstack([x0, w0])
        want = np.hstack([q, np.asarray(query.disturbance_values, dtype=np.float64)])
        scale += [KAPPA_SCALE] * len(dist_cols)
    idx = nearest(want, key, np.array(scale))
    return TransitionSet(
        system=query.system,
        source=(
            "abfcert torcs driver, grid mode: nearest recorded transition (scaled L2 over "
            f"{','.join(cols + dist_cols)}) from '{recorded.source[:300]}'"
        ),
        states=cols,
        dt=query.dt,
        state=x0[idx].tolist(),
        next_state=x1[idx].tolist(),
        disturbances=dist_cols,
        disturbance_values=w0[idx].tolist() if dist_cols else None,
        query=list(range(len(q))),
        exact=False,
    )


def answer_local(
    query: QuerySet, recorded: TransitionSet, k: int = 32, ridge: float = 1e-3
) -> TransitionSet:
    """Each query answered by a local affine fit of the recorded velocities: the ``k``
    recorded transitions whose start (state and queried curvatures) is nearest in the scaled
    metric of :func:`answer_grid`, ``f̂ = (s′ − s)/Δt ≈ c + A z`` fitted by ridge-regularised
    least squares in the scaled coordinates ``z`` centred on the query, and evaluated there:
    ``state`` is the query, ``next_state = q + Δt c``. Recorded data only (no reset), like
    ``grid``; unlike it, nearby queries get different answers, so finite-difference Jacobians
    of the answers are the fit's slopes instead of differences between unrelated records."""
    from sklearn.neighbors import KDTree

    cols = _columns(query)
    dist_cols = _disturbances(query)
    base = answer_grid(query, recorded)  # validates the columns and dt
    pick = [recorded.states.index(c) for c in cols]
    x0 = np.asarray(recorded.state)[:, pick]
    f = (np.asarray(recorded.next_state)[:, pick] - x0) / recorded.dt
    q = np.asarray(query.points, dtype=np.float64).reshape(-1, len(cols))
    scale = np.array([SCALES[c] for c in cols] + [KAPPA_SCALE] * len(dist_cols))
    key, want = x0, q
    if dist_cols:
        assert recorded.disturbance_values is not None and query.disturbance_values is not None
        w0 = np.asarray(recorded.disturbance_values)[
            :, [recorded.disturbances.index(w) for w in dist_cols]
        ]
        key = np.hstack([x0, w0])
        want = np.hstack([q, np.asarray(query.disturbance_values, dtype=np.float64)])
    k = min(k, key.shape[0])
    dist, idx = KDTree(key / scale).query(want / scale, k=k)
    z = (key[idx] - want[:, None, :]) / scale  # (Q, k, m)
    design = np.concatenate([np.ones((*z.shape[:2], 1)), z], axis=2)
    gram = np.einsum("qki,qkj->qij", design, design) + ridge * np.eye(design.shape[2])
    rhs = np.einsum("qki,qkj->qij", design, f[idx])
    coef = np.linalg.solve(gram, rhs)  # (Q, 1 + m, n)
    f_q = coef[:, 0, :]
    return TransitionSet(
        system=query.system,
        source=(
            f"abfcert torcs driver, local mode: affine fit of the {k} nearest recorded "
            f"transitions (scaled L2 over {','.join(cols + dist_cols)}; median distance of the "
            f"farthest {float(np.median(dist[:, -1])):.3g}) from '{recorded.source[:300]}'"
        ),
        states=cols,
        dt=query.dt,
        state=q.tolist(),
        next_state=(q + query.dt * f_q).tolist(),
        disturbances=dist_cols,
        disturbance_values=base.disturbance_values,
        query=list(range(len(q))),
        exact=False,
    )


def track_places(s: Session, spacing: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """Distances along the track every ``spacing`` m and the curvatures there (all of
    :data:`CURVATURES`), read by placing the car on the centre line."""
    length = float(s.state[S["track_length"]])
    dists = np.arange(spacing / 2, length, spacing)
    kappas = np.empty((dists.size, len(CURVATURES)))
    for j, d in enumerate(dists):
        x = s.place(Pose(float(d), 0.0, 0.0, TARGET_SPEED))
        kappas[j] = [x[S[c]] for c in CURVATURES]
    return dists, kappas


def answer_state(
    query: QuerySet,
    policy: MlpPolicy,
    *,
    track: str = "g-track-1",
    locations: int = 16,
    timeouts: Timeouts | None = None,
    say: Callable[[str], None] = print,
) -> TransitionSet:
    """Place TORCS at each query. Without disturbances, query ``i`` goes to the ``i mod
    locations``-th of ``locations`` places spread along the track; with disturbances
    (curvatures), to a place whose curvatures are nearest the requested ones (cycling over
    the equally near places), and ``disturbance_values`` says what the track had there."""
    cols = _columns(query)
    dist_cols = _disturbances(query)
    k = periods(query.dt)
    fine = one_physics_step(query.dt)
    actor = policy_actor(policy)
    col_index = [S[c] for c in cols]
    fine_index = [S[c + "_fine"] for c in cols]
    w_index = [CURVATURES.index(w) for w in dist_cols]
    rows0: list[list[float]] = []
    rows1: list[list[float]] = []
    used_w: list[list[float]] = []
    answered: list[int] = []
    refused = 0
    with Session(Race(track=track), timeouts=timeouts) as s:
        if not s.reset_supported:
            raise TorcsError("state mode needs in-process reset, which is disabled here")
        length = float(s.state[S["track_length"]])
        spread = [(j + 0.5) * length / locations for j in range(locations)]
        if dist_cols:
            dists, kappas = track_places(s)
            kappas = kappas[:, w_index]
        for i, point in enumerate(query.points):
            v = dict(DEFAULTS)
            v.update(zip(cols, point, strict=True))
            if dist_cols:
                assert query.disturbance_values is not None
                gap = np.abs(kappas - np.asarray(query.disturbance_values[i])).max(axis=1)
                best = np.flatnonzero(gap <= gap.min() + 1e-12)
                place = float(dists[best[i % best.size]])
            else:
                place = spread[i % locations]
            pose = Pose(place, v["d_e"], v["theta_e"], v["v_x"], v["v_y"], v["r"])
            try:
                x = s.place(pose)
            except TorcsError:
                refused += 1
                continue
            start = x[col_index].tolist()
            w = [float(x[S[c]]) for c in dist_cols]
            for _ in range(k):
                x = s.step(*commands(actor(x)))
            rows0.append(start)
            rows1.append(x[fine_index if fine else col_index].tolist())
            used_w.append(w)
            answered.append(i)
            if (i + 1) % 5000 == 0:
                say(f"{i + 1}/{len(query.points)} queries answered")
    if refused:
        say(f"{refused} queries could not be placed (v_x <= 0, |θ_e| > 1.5 or off the track)")
    where = (
        "at the places nearest the queried curvature"
        if dist_cols
        else (f"at {locations} places along the track")
    )
    return TransitionSet(
        system=query.system,
        source=(
            f"abfcert torcs driver, state mode: TORCS {track} placed at each query {where} "
            "(read-back state, float32), policy driven for "
            + (
                "one 20 ms period, answered after its first 2 ms physics step"
                if fine
                else f"{k} x 20 ms"
            )
        ),
        states=cols,
        dt=query.dt,
        state=rows0,
        next_state=rows1,
        disturbances=dist_cols,
        disturbance_values=used_w if dist_cols else None,
        query=answered,
        exact=True,
    )


def read_queries(path: Path) -> QuerySet:
    try:
        return QuerySet.model_validate_json(Path(path).read_text())
    except OSError as e:
        raise InputError(f"cannot read {path}: {e.strerror}") from None
    except ValidationError as e:
        first = e.errors()[0]
        loc = ".".join(str(p) for p in first["loc"])
        raise InputError(f"{path}: {first['msg']}", field=loc or None) from None


def read_transitions(path: Path) -> TransitionSet:
    try:
        return TransitionSet.model_validate_json(Path(path).read_text())
    except OSError as e:
        raise InputError(f"cannot read {path}: {e.strerror}") from None
    except ValidationError as e:
        first = e.errors()[0]
        loc = ".".join(str(p) for p in first["loc"])
        raise InputError(f"{path}: {first['msg']}", field=loc or None) from None


def answer_file(
    queries: Path,
    policy: Path | None,
    *,
    mode: str,
    recorded: Path | None = None,
    track: str = "g-track-1",
    locations: int = 16,
    say: Callable[[str], None] = print,
) -> TransitionSet:
    q = read_queries(queries)
    if mode in ("grid", "local"):
        if recorded is None:
            raise InputError(f"{mode} mode answers from recorded transitions: give --recorded")
        data = read_transitions(recorded)
        return answer_grid(q, data) if mode == "grid" else answer_local(q, data)
    if mode == "state":
        if policy is None:
            raise InputError("state mode drives the policy: give --policy")
        return answer_state(q, load(policy), track=track, locations=locations, say=say)
    raise InputError("mode must be 'grid', 'local' or 'state'", field="mode")
