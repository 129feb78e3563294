"""Hidden-state invariance: for a barrier over observed dimensions, "for all h ∈ H" is sound
only if the hidden states stay in H. We try to prove it: on every face of H, over every cell of
``{B ≥ 0} ∩ D`` (cells not proved outside) × the face × W, the hidden flow points into H
(``ḣ_k > 0`` on the face ``h_k = lo_k``, ``ḣ_k < 0`` on ``h_k = hi_k``). Failing cells are
bisected (observed dimensions) within the leaf budget; a cell where, at a point, the hidden
flow provably points *out* of H over the whole face is a proven failure and stops there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abfcert.check.bisect import prove_by_bisection
from abfcert.check.bounds import control_bounds, f_bounds, variable_boxes
from abfcert.check.enclosure import nonnegative_at_centre
from abfcert.check.grid import Grid
from abfcert.check.problem import Problem
from abfcert.check.settings import Settings
from abfcert.interval.batching import map_fixed_batches
from abfcert.interval.rounding import F64


@dataclass(frozen=True)
class HiddenResult:
    proved: bool
    faces_checked: int
    failed: int
    proven_outward: int = 0  # (cell, face) pairs where the flow provably leaves H somewhere


def _face_margin(
    p: Problem, lo: F64, hi: F64, k: int, upper: bool, tight: bool, *, high: bool = False
) -> F64:
    """Lower bound (``high``: upper bound) of the inward hidden velocity on one face, per
    cell."""

    def rows(a: F64, b: F64) -> tuple[F64]:
        v_lo, v_hi = variable_boxes(p, a, b)
        col = p.hidden_columns[k]
        face = p.var_hi[col] if upper else p.var_lo[col]
        v_lo[:, col] = face
        v_hi[:, col] = face
        if p.hold_dt is None:
            u_lo, u_hi = control_bounds(p, v_lo, v_hi, tight=tight)
        else:  # a held control may come from anywhere earlier: the whole actuator box
            u_lo = np.broadcast_to(p.control_lo, (a.shape[0], p.control_lo.size))
            u_hi = np.broadcast_to(p.control_hi, (a.shape[0], p.control_hi.size))
        f_lo, f_hi = f_bounds(p, v_lo, v_hi, u_lo, u_hi)
        j = p.f_hidden[k]
        if high:
            return ((-f_lo[:, j]) if upper else f_hi[:, j],)
        return ((-f_hi[:, j]) if upper else f_lo[:, j],)

    return map_fixed_batches(rows, [lo, hi])[0]


@dataclass(frozen=True)
class FaceResult:
    """One face of H: the hidden state, which end, and the cells where inflow failed (of them,
    ``refuted`` where the flow provably leaves H)."""

    dim: str
    upper: bool
    cells: int
    failed: np.ndarray  # indices into the checked cells
    refuted: np.ndarray


def face_results(p: Problem, grid: Grid, s: Settings, cells: np.ndarray) -> list[FaceResult]:
    """The inflow proof on every face of H, over the given base cells (bisected within the leaf
    budget; a provably outward point stops its cell)."""
    base_lo, base_hi = grid.boxes(cells)
    out = []
    for k in range(len(p.hidden)):
        for upper in (False, True):

            def inward(a: F64, b: F64, k: int = k, upper: bool = upper) -> tuple[np.ndarray, F64]:
                margin = _face_margin(p, a, b, k, upper, s.tight)
                return np.asarray(margin > 0), margin

            def outward(a: F64, b: F64, k: int = k, upper: bool = upper) -> np.ndarray:
                # at a point of {B ≥ 0} the flow leaves H everywhere on the face, for every w
                c = 0.5 * a + 0.5 * b
                out = _face_margin(p, c, c, k, upper, s.tight, high=True) < 0
                return np.asarray(out & nonnegative_at_centre(p, c, c))

            proof = prove_by_bisection(
                base_lo,
                base_hi,
                inward,
                depth=s.depth,
                max_leaves=s.max_leaves_per_cell,
                refute=outward,
            )
            out.append(FaceResult(p.hidden[k], upper, int(cells.size), proof.failed, proof.refuted))
    return out


def check_hidden(p: Problem, grid: Grid, s: Settings, cells: np.ndarray) -> HiddenResult:
    if not p.hidden:
        return HiddenResult(True, 0, 0)
    faces = face_results(p, grid, s, cells)
    failed = sum(f.failed.size for f in faces)
    proven = sum(f.refuted.size for f in faces)
    return HiddenResult(failed == 0, sum(f.cells for f in faces), failed, proven)


def recorded_outside_share(
    p: Problem, full_states: F64, dims: list[str], near: np.ndarray | None
) -> float | None:
    """Share of recorded full states (optionally only those flagged ``near``) whose hidden part
    lies outside H."""
    if full_states.shape[0] == 0 or not p.hidden:
        return None
    cols = [dims.index(h) for h in p.hidden]
    hv = full_states[:, cols]
    lo = p.var_lo[list(p.hidden_columns)]
    hi = p.var_hi[list(p.hidden_columns)]
    out = np.asarray(((hv < lo) | (hv > hi)).any(axis=1))
    if near is not None:
        if not near.any():
            return None
        out = out[near]
    return float(out.mean())
