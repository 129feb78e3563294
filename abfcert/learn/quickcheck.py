"""The adversarial loop's quick check, through the checker's public API.

Interval mode: ``abfcert.check(candidate, settings=build_settings(depth=0,
near_boundary_only=True))``, the interval algorithm without refinement or witness search, so
only the cells near B = 0 do real work. Sampled mode (the paper's loop): the checker writes its
queries (boundary cells, hidden states synthesized from the candidate's recorded full states),
a driver answers them (the equations driver, or a simulator's: TORCS), and :func:`abfcert.check.sampled.check_sampled` estimates.
Counterexamples are :func:`abfcert.check.run.uncertified_points` (the centres of the
uncertified cells). Cells whose sign of B is prescribed — the unsafe boxes and the cells
touching ∂D (B < 0, separation and enclosure), the initial box (B ≥ 0) — are screened in float
at their centres and the suspects bounded soundly with the checker's own value bounds; the
failures come back as states that must be unsafe (or safe). The final, full check is the one
that counts.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


def barrier_screen(
    block: dict[str, Any], x: np.ndarray, chunk: int = 4096
) -> tuple[np.ndarray, np.ndarray]:
    """B and ∇B (physical coordinates) of a one-hidden-layer tanh barrier block at points."""
    off = np.array([m["offset"] for m in block["inputs"]])
    sc = np.array([m["scale"] for m in block["inputs"]])
    w1, b1 = np.array(block["layers"][0]["weights"]), np.array(block["layers"][0]["bias"])
    w2, b2 = np.array(block["layers"][1]["weights"])[0], float(block["layers"][1]["bias"][0])
    b = np.empty(x.shape[0])
    g = np.empty_like(x)
    for a in range(0, x.shape[0], chunk):
        z = ((x[a : a + chunk] - off) / sc) @ w1.T + b1
        t = np.tanh(z)
        b[a : a + chunk] = t @ w2 + b2
        g[a : a + chunk] = (((1.0 - t * t) * w2) @ w1) / sc
    return b, g


@dataclass
class QuickResult:
    boundary: int
    certified: int
    certified_with_zero: int
    uncertified: int
    epsilon: float | None
    per_class: dict[str, float | None]
    verdict_value: float | None
    counterexamples: np.ndarray
    seconds: float
    enclosure_failed: int = 0
    must_be_unsafe: np.ndarray = field(default_factory=lambda: np.empty((0, 3)))
    must_be_safe: np.ndarray = field(default_factory=lambda: np.empty((0, 3)))
    mode: str = "interval"
    # worst_signs: prescribed-sign cells with B wrong at a point (must be unsafe, must be safe)
    sign_wrong: tuple[int, int] | None = None


Boxes = list[tuple[np.ndarray, np.ndarray]]


Answer = Callable[[bytes, bytes], Any]
"""A driver: (candidate bytes, the checker's QuerySet bytes) -> a TransitionSet."""


def equations_answer(substeps: int = 2) -> Answer:
    """The built-in equations driver (RK4 × ``substeps``, control held)."""
    from abfcert.drivers.equations import answer

    return lambda data, queries: answer(data, queries, substeps=substeps)


def sampled_check(
    data: bytes,
    workers: int = 1,
    substeps: int = 2,
    answer: Answer | None = None,
    keep_transitions: Path | None = None,
) -> Any:
    """The paper's sampled mode on a candidate that carries its constants: the checker's
    queries, answered by ``answer`` (default: the built-in equations driver), then the
    estimate (an :class:`abfcert.api.Certificate`); the transitions are copied to
    ``keep_transitions`` when given."""
    import tempfile

    import abfcert
    from abfcert.api import build_settings
    from abfcert.attest import write_atomic
    from abfcert.check.sampled import emit_queries

    driver = answer or equations_answer(substeps)
    with tempfile.TemporaryDirectory() as d:
        q = Path(d) / "queries.json"
        emit_queries(data, q)
        t = Path(d) / "transitions.json"
        t.write_text(driver(data, q.read_bytes()).model_dump_json())
        if keep_transitions is not None:
            write_atomic(keep_transitions, t.read_bytes())
        return abfcert.check(
            data, settings=build_settings(mode="sampled", workers=workers), transitions=t
        )


@dataclass(frozen=True)
class RefinedEstimate:
    """ε after refinement, estimated from a sample of the open cells: of each open cell a
    share ``bad`` stays open (ε's numerator) and a share ``closed_zero`` is certified *with*
    a proven zero (it joins ε's denominator; a cell certified without a zero does not count in
    ε, as in the checker's own ε)."""

    bad: float
    closed_zero: float

    def epsilon(self, uncertified: int, certified_with_zero: int) -> float | None:
        """ε of a set of cells with these unrefined counts."""
        num = uncertified * self.bad
        den = num + certified_with_zero + uncertified * self.closed_zero
        return None if den == 0 else num / den


class QuickChecker:
    """Quick checks of candidates on one fixed grid."""

    def __init__(
        self,
        lo: np.ndarray,
        hi: np.ndarray,
        cells: tuple[int, ...],
        *,
        workers: int = 2,
        safety: float = 2.0,
        substeps: int = 2,
        answer: Answer | None = None,
        refine_sample: int = 0,
        refine_leaves: int = 512,
        seed: int = 0,
        worst_signs: int = 0,
    ) -> None:
        from abfcert.check.grid import Grid

        self.worst_signs = worst_signs
        self.refine_sample = refine_sample
        self.refine_leaves = refine_leaves
        self._rng = np.random.default_rng(seed)
        self.grid = Grid.build(list(lo), list(hi), list(cells))
        self.workers = workers
        self.substeps = substeps
        self.answer = answer  # the sampled mode's driver (None: the equations driver)
        self.safety = safety
        empty = (np.empty((0, lo.size)), np.empty((0, lo.size)))
        self._neg: tuple[np.ndarray, np.ndarray] = empty
        self._pos: tuple[np.ndarray, np.ndarray] = empty
        self._neg_part: tuple[np.ndarray, np.ndarray] = empty
        self._pos_part: tuple[np.ndarray, np.ndarray] = empty

    def set_cells(self, unsafe: Boxes, initial: Boxes) -> None:
        """Register the cells whose sign of B is prescribed: the unsafe boxes and the cells
        touching ∂D (B < 0), the initial boxes (B ≥ 0); boxes as full (lo, hi) vectors. Also,
        for ``worst_signs``, the part of each cell where the check prescribes the sign, as the
        check bounds it: a cell touching ∂D whole, else its intersection with the box."""

        def meeting(boxes: Boxes) -> np.ndarray:
            parts = [self.grid.cells_meeting(list(a), list(b)) for a, b in boxes]
            return np.unique(np.concatenate(parts)) if parts else np.empty(0, np.int64)

        def parts(boxes: Boxes, whole: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            w_lo, w_hi = self.grid.boxes(whole)
            los, his = [w_lo], [w_hi]
            for a, b in boxes:
                c = np.setdiff1d(self.grid.cells_meeting(list(a), list(b)), whole)
                lo, hi = self.grid.boxes(c)
                los.append(np.maximum(lo, a))  # max/min of floats are exact
                his.append(np.minimum(hi, b))
            return np.concatenate(los), np.concatenate(his)

        faces = np.nonzero(self.grid.touches_boundary(np.arange(self.grid.n_cells)))[0]
        self._neg = self.grid.boxes(np.union1d(meeting(unsafe), faces))
        self._pos = self.grid.boxes(meeting(initial))
        self._neg_part = parts(unsafe, faces)
        self._pos_part = parts(initial, np.empty(0, np.int64))

    def sign_failures(
        self, problem: Any, barrier: dict[str, Any]
    ) -> tuple[np.ndarray, np.ndarray, tuple[int, int] | None]:
        """Centres of prescribed-sign cells whose interval bound of B (no refinement) does not
        prove the sign: (must be unsafe, must be safe, None). With ``worst_signs = n``:
        instead, in the part of each failing cell where the check prescribes the sign, the
        point of its centre and eight seeded random ones where float B is most wrong, the
        ``n`` most wrong first; and the third item counts, per side, the cells where float B
        has the wrong sign at one of them (the check proves such a failure at a point, and rejects the
        candidate whatever its ε). In 4-D and up most failing cells fail by the bound's
        looseness only, and a random pick of them rarely meets the cells where B really has
        the wrong sign."""
        from abfcert.check.bounds import value_bounds

        out, wrong = [], []
        cells = (self._neg_part, self._pos_part) if self.worst_signs else (self._neg, self._pos)
        for (lo, hi), sign in zip(cells, (-1.0, 1.0), strict=True):
            if lo.shape[0] == 0:  # no prescribed-sign cells registered
                out.append(np.empty((0, lo.shape[1])))
                wrong.append(0)
                continue
            x = 0.5 * lo + 0.5 * hi
            b, g = barrier_screen(barrier, x)
            reach = self.safety * (np.abs(g) * 0.5 * (hi - lo)).sum(axis=1)
            k = np.nonzero(sign * b - reach <= 0.0)[0]
            if k.size == 0:
                out.append(np.empty((0, x.shape[1])))
                wrong.append(0)
                continue
            b_lo, b_hi = value_bounds(problem, lo[k], hi[k])
            fails = b_hi >= 0 if sign < 0 else b_lo < 0
            k = k[fails]
            if self.worst_signs:
                pts, n_wrong = self._most_wrong(problem, lo[k], hi[k], sign)
                out.append(pts)
                wrong.append(n_wrong)
            else:
                out.append(x[k])
        return out[0], out[1], (wrong[0], wrong[1]) if self.worst_signs else None

    def _most_wrong(
        self, problem: Any, lo: np.ndarray, hi: np.ndarray, sign: float
    ) -> tuple[np.ndarray, int]:
        """Per cell the most wrong of its centre and 8 random points (float B against the
        prescribed ``sign``), then the :attr:`worst_signs` most wrong cells, worst first; and
        the number of cells where B has the wrong sign at one of the points (B ≥ 0 where it
        must be negative, B < 0 where it must be nonnegative)."""
        n, d = lo.shape
        pts = np.concatenate(
            [
                (0.5 * lo + 0.5 * hi)[:, None, :],
                lo[:, None, :] + (hi - lo)[:, None, :] * self._rng.random((n, 8, d)),
            ],
            axis=1,
        )
        b = problem.barrier.points(pts.reshape(-1, d)).reshape(n, 9)
        wrong = -sign * b  # > 0 (or = 0 where B must be negative): the wrong sign
        j = np.argmax(wrong, axis=1)
        rows = np.arange(n)
        worst = wrong[rows, j]
        n_wrong = int((worst >= 0).sum() if sign < 0 else (worst > 0).sum())
        order = np.argsort(-worst, kind="stable")[: self.worst_signs]
        return pts[rows, j][order], n_wrong

    def run(self, data: bytes, barrier: dict[str, Any], mode: str = "interval") -> QuickResult:
        import abfcert
        from abfcert.api import build_settings
        from abfcert.check.run import uncertified_points

        t0 = time.perf_counter()
        if mode == "sampled":
            cert = sampled_check(data, self.workers, self.substeps, self.answer)
        else:
            cert = abfcert.check(
                data,
                settings=build_settings(depth=0, near_boundary_only=True, workers=self.workers),
            )
        p = cert.predicate
        neg, pos, sign_wrong = self.sign_failures(cert.result.problem, barrier)
        unc, certified, eps = p.counts.uncertified, p.counts.certified, p.epsilon.cells
        per_class = {c.dim: c.epsilon for c in p.epsilon.per_class}
        worst, points = p.epsilon.verdict_value, uncertified_points(cert.result)
        cwz = p.counts.certified_with_zero
        if self.refine_sample and mode == "interval" and unc:
            bad, closed_zero, points = self._refined_sample(cert.result)
            est = RefinedEstimate(bad, closed_zero)
            eps = est.epsilon(unc, cwz)
            certified += unc - round(unc * bad)
            cwz += round(unc * closed_zero)
            per_class = {
                c.dim: est.epsilon(c.uncertified, c.denominator - c.uncertified)
                for c in p.epsilon.per_class
            }
            vals = [v for v in per_class.values() if v is not None]
            worst = max(vals) if vals else eps
            unc = round(unc * bad)
        return QuickResult(
            boundary=p.counts.boundary,
            certified=certified,
            certified_with_zero=cwz,
            uncertified=unc,
            epsilon=eps,
            per_class=per_class,
            verdict_value=worst,
            counterexamples=points,
            seconds=time.perf_counter() - t0,
            enclosure_failed=p.enclosure.failed,
            must_be_unsafe=neg,
            must_be_safe=pos,
            mode=mode,
            sign_wrong=sign_wrong,
        )

    def _refined_sample(self, result: Any) -> tuple[float, float, np.ndarray]:
        """Refine a random sample of the uncertified boundary cells: the share still
        uncertified, the share certified that holds a proven zero (what the two add to ε's
        numerator and denominator, per open cell), and the centres of the open cells'
        pending leaves' hulls and any proven witnesses (the counterexamples)."""
        from abfcert.check.cells import CERTIFIED, refine_cells
        from abfcert.check.run import counterexample_points
        from abfcert.check.sections import boundary_status
        from abfcert.check.settings import Settings

        c = result.cells
        open_rows = np.nonzero(boundary_status(c) != CERTIFIED)[0]
        n = min(self.refine_sample, open_rows.size)
        rows = np.sort(self._rng.choice(open_rows, size=n, replace=False))
        pick = c.b_index[rows]
        s = Settings(split="cyclic", max_leaves_per_cell=self.refine_leaves, workers=1)
        r = refine_cells(result.problem, self.grid, s, pick, self.refine_leaves)
        bad = r.status != CERTIFIED
        closed_zero = ~bad & c.zero[rows]
        pts = counterexample_points(
            r.leak_lo[bad], r.leak_hi[bad], r.witnesses, result.problem.dim_columns
        )
        return float(bad.mean()), float(closed_zero.mean()), pts

    def __enter__(self) -> QuickChecker:
        return self

    def __exit__(self, *exc: object) -> None:
        return None
