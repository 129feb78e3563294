"""Looking for a hidden box H the checker can prove invariant (one attack on the gap between
the sampled estimate and the sound certificate).

:func:`face_report` runs the checker's own inflow proof (:func:`abfcert.check.hidden.
face_results`) on every face of a candidate's H over the cells of {B ≥ 0} ∩ D (the cells not
proved outside), and says which faces fail where. :func:`grow_box` pushes every failing face
outwards by ``step`` times the box's width in that dimension (clipped to the instance's
full-state box, which keeps v_x away from the slip angles' pole) until every face is proved or
``max_iter`` is reached: the hidden flows grow restoring with distance (−25 v_y/v_x in v̇_y,
−25.2 r/v_x in ṙ), so a large enough box may close. Each candidate box is a real candidate
checked by the real checker; nothing here is trusted.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from abfcert.learn.instance import Instance


@dataclass(frozen=True)
class Faces:
    lo: list[float]
    hi: list[float]
    cells: int  # cells of {B ≥ 0} ∩ D checked per face
    failed: dict[str, int]  # "v_x lo" → failed cells
    seconds: float

    @property
    def proved(self) -> bool:
        return not any(self.failed.values())


def with_box(candidate: dict[str, Any], lo: np.ndarray, hi: np.ndarray) -> bytes:
    """The candidate with its hidden box replaced (bytes, validated)."""
    from abfcert.learn import candidate as cbuild

    c = json.loads(json.dumps(candidate))
    c["hidden"]["lo"] = [float(v) for v in lo]
    c["hidden"]["hi"] = [float(v) for v in hi]
    return cbuild.to_bytes(c)


def face_report(data: bytes, depth: int = 0) -> Faces:
    """Every face of the candidate's H, proved or not, by the checker."""
    import time

    from abfcert.check.cells import OUTSIDE, classify
    from abfcert.check.grid import Grid
    from abfcert.check.hidden import face_results
    from abfcert.check.problem import compile_candidate
    from abfcert.check.settings import Settings
    from abfcert.schema import load_candidate

    t = time.perf_counter()
    cand = load_candidate(data)
    p = compile_candidate(cand)
    grid = Grid.build(cand.domain.lo, cand.domain.hi, cand.grid.cells)
    s = Settings(depth=depth)
    status, _, _ = classify(p, grid, s, np.arange(grid.n_cells, dtype=np.int64))
    cells = np.nonzero(status != OUTSIDE)[0]
    res = face_results(p, grid, s, cells)
    assert cand.hidden is not None
    return Faces(
        list(cand.hidden.lo),
        list(cand.hidden.hi),
        int(cells.size),
        {f"{r.dim} {'hi' if r.upper else 'lo'}": int(r.failed.size) for r in res},
        round(time.perf_counter() - t, 1),
    )


@dataclass
class Growth:
    history: list[Faces] = field(default_factory=list)

    @property
    def last(self) -> Faces:
        return self.history[-1]


def grow_box(
    instance: Instance,
    candidate: dict[str, Any],
    *,
    step: float = 0.25,
    max_iter: int = 12,
    depth: int = 0,
    say: Any = None,
) -> Growth:
    """Push the failing faces of the candidate's H outwards until all are proved (or give up)."""
    cols = list(instance.hidden_columns)
    floor, ceil = instance.state_lo[cols], instance.state_hi[cols]
    lo = np.array(candidate["hidden"]["lo"], dtype=np.float64)
    hi = np.array(candidate["hidden"]["hi"], dtype=np.float64)
    out = Growth()
    for _ in range(max_iter):
        faces = face_report(with_box(candidate, lo, hi), depth)
        out.history.append(faces)
        if say is not None:
            say(
                f"H {np.round(lo, 3).tolist()} .. {np.round(hi, 3).tolist()}: failed {faces.failed}"
            )
        if faces.proved:
            break
        width = hi - lo
        for k, name in enumerate(instance.hidden):
            if faces.failed[f"{name} lo"]:
                lo[k] = max(lo[k] - step * width[k], floor[k])
            if faces.failed[f"{name} hi"]:
                hi[k] = min(hi[k] + step * width[k], ceil[k])
    return out
