"""Checks on a certificate before it is drawn: every box and point has one entry per grid
dimension, the grid's numbers agree, and the per-class counts the tables show are those of the
per-cell decisions the figures show. A damaged file is a one-line error, not a crash or a
report that contradicts itself."""

from __future__ import annotations

import math

import numpy as np

from abfcert.errors import InputError
from abfcert.schema.certificate import Box, Predicate


def _box(b: Box, d: int, where: str) -> str | None:
    if len(b.lo) != d or len(b.hi) != d:
        return f"{where} has {len(b.lo)}/{len(b.hi)} bounds for {d} dimensions"
    return None


def shape_problem(pred: Predicate) -> str | None:
    g = pred.grid
    d = len(g.dims)
    if d == 0 or not (len(g.cells) == len(g.lo) == len(g.hi) == d):
        return "grid: dims, cells, lo and hi must have one entry per dimension"
    if any(n < 1 for n in g.cells) or g.total != math.prod(g.cells):
        return f"grid: total {g.total} is not the product of cells {g.cells}"
    if not all(a < b for a, b in zip(g.lo, g.hi, strict=True)):
        return "grid: lo must be below hi in every dimension"
    for r in pred.leaking_regions:
        if (p := _box(r.box, d, f"leaking_regions[{r.id}].box")) or (
            r.witness and (p := _box(r.witness.box, d, f"leaking_regions[{r.id}].witness.box"))
        ):
            return p
    for k, w in enumerate(pred.witnesses):
        if p := _box(w.box, d, f"witnesses[{k}].box"):
            return p
        if len(w.p_minus) != d or len(w.p_plus) != d:
            return f"witnesses[{k}]: points need {d} coordinates"
    if pred.hidden.box is not None and len(pred.hidden.box.lo) != len(pred.hidden.dims):
        return "hidden.box does not match hidden.dims"
    return None


def counts_problem(pred: Predicate, status: np.ndarray) -> str | None:
    """Whether the per-class counts are those of the per-cell decisions the figures draw."""
    n = np.bincount(status.ravel(), minlength=5)
    c = pred.counts
    got = (c.outside, c.inside, c.certified, c.undecided, c.violation)
    if tuple(int(k) for k in n[:5]) != got:
        return f"counts {got} differ from the decisions' {tuple(int(k) for k in n[:5])}"
    if (
        c.boundary != c.certified + c.undecided + c.violation
        or c.uncertified != c.undecided + c.violation
    ):
        return "counts: boundary or uncertified do not add up"
    return None


def check_shapes(pred: Predicate) -> None:
    problem = shape_problem(pred)
    if problem is not None:
        raise InputError(f"certificate is malformed: {problem}")
