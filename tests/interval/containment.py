"""Containment checks for the elementwise interval layer, as plain functions.

Each check evaluates the fast operation on a whole batch (vectorised), then compares every
result with a reference enclosure from :mod:`tests.reference`:

* **interval containment**: the fast interval must contain the reference range over the
  input interval (exact rationals for ``+ − × ÷`` and powers, mpmath ``iv`` otherwise);
* **point containment**: for both endpoints and random floats inside the input, the exact
  value (a Fraction, or an ``iv`` enclosure of the point value) must lie in the fast interval.

They return the *number of violations* (0 means sound on this batch) and append readable
descriptions to ``examples`` if given, so the mutation tests can call them directly and
assert that a deliberately broken implementation is caught.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from fractions import Fraction
from typing import Any

import numpy as np
import sympy

from abfcert.interval import core
from abfcert.interval import elementary as el
from abfcert.interval.compiler import Program
from abfcert.interval.core import Interval
from tests.reference import (
    encloses,
    ends,
    exact_pow_range,
    exact_range,
    iv_eval_sympy,
    ref_box,
    ref_interval,
)

from .samples import F64, box_batch, points_inside

FAST_UNARY: dict[str, Callable[[Interval], Interval]] = {
    "exp": lambda a: el.exp(a),
    "log": lambda a: el.log(a),
    "sqrt": lambda a: el.sqrt(a),
    "sin": lambda a: el.sin(a),
    "cos": lambda a: el.cos(a),
    "tan": lambda a: el.tan(a),
    "atan": lambda a: el.atan(a),
    "tanh": lambda a: el.tanh(a),
    "sigmoid": lambda a: el.sigmoid(a),
    "softplus": lambda a: el.softplus(a),
    "relu": lambda a: el.relu(a),
    "abs": lambda a: el.abs_(a),
    "square": lambda a: core.square(a),
}
"""Looked up through the modules at call time, so monkeypatched internals take effect."""

FAST_BINARY: dict[str, Callable[[Interval, Interval], Interval]] = {
    "add": lambda a, b: core.add(a, b),
    "sub": lambda a, b: core.sub(a, b),
    "mul": lambda a, b: core.mul(a, b),
    "div": lambda a, b: core.div(a, b),
    "min": lambda a, b: el.minimum(a, b),
    "max": lambda a, b: el.maximum(a, b),
    "atan2": lambda y, x: el.atan2(y, x),
}

EXACT_BINARY = frozenset({"add", "sub", "mul", "div", "min", "max"})

_MAX_EXAMPLES = 8


class _Tally:
    def __init__(self, examples: list[str] | None) -> None:
        self.count = 0
        self.examples = examples

    def fail(self, message: str) -> None:
        self.count += 1
        if self.examples is not None and len(self.examples) < _MAX_EXAMPLES:
            self.examples.append(message)


def _fmt(ref: tuple[Any, Any] | None) -> str:
    if ref is None:
        return "empty"
    return f"[{ref[0]}, {ref[1]}]"


def _exact_point(op: str, p: float, q: float) -> Fraction | None:
    a, b = Fraction(p), Fraction(q)
    if op == "add":
        return a + b
    if op == "sub":
        return a - b
    if op == "mul":
        return a * b
    if op == "div":
        return None if b == 0 else a / b
    if op == "min":
        return min(a, b)
    if op == "max":
        return max(a, b)
    raise KeyError(op)


def check_unary(
    name: str,
    lo: F64,
    hi: F64,
    rng: np.random.Generator,
    *,
    points: int = 2,
    examples: list[str] | None = None,
) -> int:
    """Violations of ``FAST_UNARY[name]`` against the mpmath reference on ``[lo, hi]``."""
    fast = FAST_UNARY[name](Interval(lo.copy(), hi.copy()))
    pts = points_inside(rng, lo, hi, points)
    tally = _Tally(examples)
    for i in range(lo.size):
        f_lo, f_hi = float(fast.lo[i]), float(fast.hi[i])
        a, b = float(lo[i]), float(hi[i])
        ref = ref_interval(name, a, b)
        if not encloses(f_lo, f_hi, ref):
            tally.fail(f"{name}([{a!r}, {b!r}]) = [{f_lo!r}, {f_hi!r}] misses {_fmt(ref)}")
            continue
        for p in np.unique(pts[i]):
            x = float(p)
            ref_p = ref_interval(name, x, x)
            if not encloses(f_lo, f_hi, ref_p):
                tally.fail(
                    f"{name}([{a!r}, {b!r}]) = [{f_lo!r}, {f_hi!r}] misses "
                    f"{name}({x!r}) ∈ {_fmt(ref_p)}"
                )
                break
    return tally.count


def check_binary(
    name: str,
    a_lo: F64,
    a_hi: F64,
    b_lo: F64,
    b_hi: F64,
    rng: np.random.Generator,
    *,
    points: int = 2,
    examples: list[str] | None = None,
) -> int:
    """Violations of ``FAST_BINARY[name]`` (``atan2`` takes ``(y, x)``) on the boxes."""
    fast = FAST_BINARY[name](Interval(a_lo.copy(), a_hi.copy()), Interval(b_lo.copy(), b_hi.copy()))
    pa = points_inside(rng, a_lo, a_hi, points)
    pb = points_inside(rng, b_lo, b_hi, points)
    exact = name in EXACT_BINARY
    tally = _Tally(examples)
    for i in range(a_lo.size):
        f_lo, f_hi = float(fast.lo[i]), float(fast.hi[i])
        a = (float(a_lo[i]), float(a_hi[i]))
        b = (float(b_lo[i]), float(b_hi[i]))
        ref = exact_range(name, a, b) if exact else ref_box(name, a, b)
        if not encloses(f_lo, f_hi, ref):
            tally.fail(f"{name}({a!r}, {b!r}) = [{f_lo!r}, {f_hi!r}] misses {_fmt(ref)}")
            continue
        # corners first (pa/pb start and end with the endpoints), then random pairs
        pairs = [(pa[i, j], pb[i, k]) for j in (0, -1) for k in (0, -1)]
        pairs += list(zip(pa[i, 1:-1], pb[i, 1:-1], strict=True))
        for p, q in pairs:
            x, y = float(p), float(q)
            v = _exact_point(name, x, y) if exact else None
            ref_p: tuple[Any, Any] | None
            ref_p = (v, v) if v is not None else (None if exact else ref_box(name, (x, x), (y, y)))
            if not encloses(f_lo, f_hi, ref_p):
                tally.fail(
                    f"{name}({a!r}, {b!r}) = [{f_lo!r}, {f_hi!r}] misses "
                    f"{name}({x!r}, {y!r}) ∈ {_fmt(ref_p)}"
                )
                break
    return tally.count


def check_pow(
    n: int,
    lo: F64,
    hi: F64,
    rng: np.random.Generator,
    *,
    points: int = 2,
    examples: list[str] | None = None,
    fast_fn: Callable[[Interval], Interval] | None = None,
) -> int:
    """Violations of ``pow_int(·, n)`` (or ``fast_fn``, e.g. ``square``) against exact
    rational powers."""
    op = fast_fn if fast_fn is not None else (lambda a: core.pow_int(a, n))
    fast = op(Interval(lo.copy(), hi.copy()))
    pts = points_inside(rng, lo, hi, points)
    tally = _Tally(examples)
    for i in range(lo.size):
        f_lo, f_hi = float(fast.lo[i]), float(fast.hi[i])
        a, b = float(lo[i]), float(hi[i])
        ref = exact_pow_range((a, b), n)
        if not encloses(f_lo, f_hi, ref):
            tally.fail(f"([{a!r}, {b!r}])**{n} = [{f_lo!r}, {f_hi!r}] misses {_fmt(ref)}")
            continue
        for p in np.unique(pts[i]):
            x = Fraction(float(p))
            if n < 0 and x == 0:
                continue
            v = x**n
            if not encloses(f_lo, f_hi, (v, v)):
                tally.fail(f"([{a!r}, {b!r}])**{n} = [{f_lo!r}, {f_hi!r}] misses {float(p)!r}**{n}")
                break
    return tally.count


def count_loose(name: str, lo: F64, hi: F64, *, rel: float = 1e-9, abs_: float = 1e-12) -> int:
    """How many fast results are wider than the reference by more than ``rel·|ref| + abs_``
    at either end (a guard against an implementation that is sound only by being useless).
    Only meaningful for inputs away from poles and overflow."""
    fast = FAST_UNARY[name](Interval(lo.copy(), hi.copy()))
    loose = 0
    for i in range(lo.size):
        ref = ref_interval(name, float(lo[i]), float(hi[i]))
        if ref is None:
            continue
        r_lo, r_hi = (float(ref[0]), float(ref[1]))  # only a tolerance test: float is fine
        tol_lo = rel * abs(r_lo) + abs_
        tol_hi = rel * abs(r_hi) + abs_
        if not (float(fast.lo[i]) >= r_lo - tol_lo and float(fast.hi[i]) <= r_hi + tol_hi):
            loose += 1
    return loose


def _sympy_ref(expr: sympy.Expr, box: dict[sympy.Symbol, tuple[float, float]]) -> Any:
    r = iv_eval_sympy(expr, box)
    if r is None:
        return None
    lo, hi = ends(r)
    # iv never produced NaN in our runs; if it did, the reference says nothing
    return "nan" if math.isnan(lo) or math.isnan(hi) else (lo, hi)


def check_program(
    prog: Program,
    expr: sympy.Expr,
    symbols: Sequence[sympy.Symbol],
    rng: np.random.Generator,
    *,
    boxes: int = 6,
    points: int = 2,
    examples: list[str] | None = None,
) -> int:
    """Violations of ``prog`` (compiled from the single output ``expr``) on a batch of random
    boxes: the interval result must contain :func:`iv_eval_sympy` of the same tree over the
    box, and its enclosure of the value at both corners and random points of the box.
    Raises :class:`tests.reference.UnsupportedExpression` if the reference cannot evaluate
    ``expr``."""
    bounds = [box_batch(rng, boxes) for _ in symbols]
    (out,) = prog.evaluate([Interval(lo, hi) for lo, hi in bounds])
    pts = [points_inside(rng, lo, hi, points) for lo, hi in bounds]
    tally = _Tally(examples)
    for i in range(boxes):
        f_lo, f_hi = float(out.lo[i]), float(out.hi[i])
        box = {s: (float(b[0][i]), float(b[1][i])) for s, b in zip(symbols, bounds, strict=True)}
        ref = _sympy_ref(expr, box)
        if ref != "nan" and not encloses(f_lo, f_hi, ref):
            tally.fail(f"{expr} over {box}: [{f_lo!r}, {f_hi!r}] misses {_fmt(ref)}")
            continue
        for j in range(points + 2):
            point = {s: (float(p[i, j]),) * 2 for s, p in zip(symbols, pts, strict=True)}
            ref_p = _sympy_ref(expr, point)
            if ref_p != "nan" and not encloses(f_lo, f_hi, ref_p):
                tally.fail(
                    f"{expr} over {box}: [{f_lo!r}, {f_hi!r}] misses {_fmt(ref_p)} at {point}"
                )
                break
    return tally.count
