"""The drawing scene of a report: the certificate's cells, and B and the boxes from a candidate.

A candidate is only used after it is shown to be the certified one: the same name, domain and
grid, and (when the caller has the file) the same SHA-256 as the certificate records.
"""

from __future__ import annotations

import numpy as np

from abfcert.check.problem import compile_candidate
from abfcert.errors import InputError
from abfcert.report.cellmap import CellMap
from abfcert.report.drawing import Region, Scene
from abfcert.report.field import Evaluator, chunked
from abfcert.report.shapes import counts_problem
from abfcert.schema.candidate import Candidate
from abfcert.schema.certificate import Predicate
from abfcert.schema.common import Box


def mismatch(pred: Predicate, c: Candidate, sha256: str | None) -> str | None:
    """Why ``c`` is not the certified candidate, or ``None``."""
    if sha256 is not None and sha256 != pred.candidate.sha256:
        return f"its sha256 {sha256} differs from the certificate's {pred.candidate.sha256}"
    g = pred.grid
    if c.name != pred.candidate.name:
        return f"its name {c.name!r} differs from the certificate's {pred.candidate.name!r}"
    if (
        list(c.domain.dims) != list(g.dims)
        or list(c.domain.lo) != list(g.lo)
        or list(c.domain.hi) != list(g.hi)
    ):
        return "its domain differs from the certificate's grid"
    if list(c.grid.cells) != list(g.cells):
        return f"its grid {c.grid.cells} differs from the certificate's {g.cells}"
    return None


def _full(
    b: Box, dims: list[str], lo: list[float], hi: list[float]
) -> tuple[np.ndarray, np.ndarray]:
    """A box over some dims, extended to the whole domain in the others."""
    a, z = np.array(lo, dtype=float), np.array(hi, dtype=float)
    for d, l, h in zip(b.dims, b.lo, b.hi, strict=True):
        if d in dims:
            a[dims.index(d)], z[dims.index(d)] = l, h
    return a, z


def barrier_evaluator(c: Candidate) -> Evaluator:
    problem = compile_candidate(c)
    width = max(len(layer.weights) for layer in c.barrier.layers)
    return chunked(problem.barrier.points, width)


def build_scene(pred: Predicate, c: Candidate | None) -> Scene:
    cm = CellMap.from_predicate(pred)
    problem = counts_problem(pred, cm.status)
    if problem is not None:
        raise InputError(f"certificate is inconsistent: {problem}")
    dims, lo, hi = list(pred.grid.dims), list(pred.grid.lo), list(pred.grid.hi)
    regions = tuple(
        Region(r.id, np.array(r.box.lo), np.array(r.box.hi), r.proven) for r in pred.leaking_regions
    )
    sampled = pred.settings.mode == "sampled"
    if c is None:
        return Scene(cm, ("",) * len(dims), regions, sampled=sampled)
    units = tuple(c.system.units.get(d, "") for d in dims)
    return Scene(
        cm,
        units,
        regions,
        sampled=sampled,
        b=barrier_evaluator(c),
        unsafe=tuple(_full(b, dims, lo, hi) for b in c.unsafe),
        initial=tuple(_full(b, dims, lo, hi) for b in c.initial),
    )


def check_candidate_matches(pred: Predicate, c: Candidate, sha256: str | None) -> None:
    problem = mismatch(pred, c, sha256)
    if problem is not None:
        raise InputError(
            f"the candidate is not the one this certificate covers: {problem}", field="candidate"
        )
