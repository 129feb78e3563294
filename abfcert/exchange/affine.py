"""Elementwise affine maps ``t ↦ α t + β`` (per column), composed in exact rationals.

Normalisations and output scalings reach us as chains of Add/Sub/Mul/Div/Neg by constants.
Their composition is an affine map with rational α, β; we keep it exact (``Fraction``) and only
then ask whether the candidate can say the *same real function* with binary64 numbers:

* as an input map ``(t − o)/s``:  s = 1/α,  o = −β/α;
* as an identity layer ``diag(w) t + b``:  w = α,  b = β;
* as a tanh squash ``low + (tanh(y) + 1)(high − low)/2``  (t = tanh y):  high = α + β,
  low = β − α  (needs α > 0).

Each form applies only when all its numbers are floats *exactly*; the certificate then covers
precisely the network the ONNX file describes.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from abfcert.errors import InputError
from abfcert.exchange.chain import Step

AFFINE_OPS = frozenset({"Add", "Sub", "Mul", "Div", "Neg"})
MIN_SCALE = 1e-12  # the candidate's smallest |scale|


@dataclass(frozen=True)
class Affine:
    """Per column ``t ↦ alpha[i] t + beta[i]``."""

    alpha: tuple[Fraction, ...]
    beta: tuple[Fraction, ...]

    @staticmethod
    def identity(width: int) -> Affine:
        return Affine((Fraction(1),) * width, (Fraction(0),) * width)

    @property
    def is_identity(self) -> bool:
        return all(a == 1 for a in self.alpha) and all(b == 0 for b in self.beta)


def compose(steps: list[Step], width: int) -> Affine:
    """The composition of the affine ``steps`` (in order) over ``width`` columns."""
    a = [Fraction(1)] * width
    b = [Fraction(0)] * width
    for s in steps:
        if s.op == "Neg":
            a, b = [-x for x in a], [-x for x in b]
            continue
        c = _constant(s, width)
        if s.op == "Add":
            b = [x + y for x, y in zip(b, c, strict=True)]
        elif s.op == "Sub" and s.dynamic == 0:
            b = [x - y for x, y in zip(b, c, strict=True)]
        elif s.op == "Sub":  # c − t
            a, b = [-x for x in a], [y - x for x, y in zip(b, c, strict=True)]
        elif s.op == "Mul":
            a = [x * y for x, y in zip(a, c, strict=True)]
            b = [x * y for x, y in zip(b, c, strict=True)]
        elif s.op == "Div" and s.dynamic == 0:
            if any(y == 0 for y in c):
                raise InputError(f"{s.label} divides by zero")
            a = [x / y for x, y in zip(a, c, strict=True)]
            b = [x / y for x, y in zip(b, c, strict=True)]
        else:
            raise InputError(f"{s.label} divides by the network's value, which is not affine")
    return Affine(tuple(a), tuple(b))


def _constant(s: Step, width: int) -> list[Fraction]:
    """The step's constant operand broadcast to ``width`` columns, as exact rationals."""
    other = [c for i, c in enumerate(s.inputs) if i != s.dynamic and c is not None]
    if len(s.inputs) != 2 or len(other) != 1:
        raise InputError(f"{s.label} needs one constant operand")
    c = other[0]
    shape = tuple(c.shape)
    if shape in ((), (1,), (1, 1)):
        flat = np.broadcast_to(c.reshape(-1), (width,))
    elif shape in ((width,), (1, width)):
        flat = c.reshape(-1)
    else:
        raise InputError(
            f"{s.label}: constant of shape {list(shape)} does not fit {width} features"
        )
    return [Fraction(float(x)) for x in flat]


def exact_float(q: Fraction) -> float | None:
    """``q`` as a binary64 number if it is one exactly, else None."""
    try:
        f = q.numerator / q.denominator  # correctly rounded int division
    except OverflowError:
        return None
    return f if np.isfinite(f) and Fraction(f) == q else None


def as_input_map(m: Affine) -> list[tuple[float, float]] | None:
    """``(offset, scale)`` per column with ``(t − offset)/scale = α t + β``, if exact."""
    out = []
    for a, b in zip(m.alpha, m.beta, strict=True):
        if a == 0:
            return None
        s, o = exact_float(1 / a), exact_float(-b / a)
        if s is None or o is None or abs(s) < MIN_SCALE:
            return None
        out.append((o, s))
    return out


def as_layer(m: Affine) -> tuple[list[float], list[float]] | None:
    """Diagonal weights and bias of the identity layer ``α t + β``, if exact."""
    w = [exact_float(a) for a in m.alpha]
    b = [exact_float(x) for x in m.beta]
    if any(x is None for x in (*w, *b)):
        return None
    return [float(x) for x in w if x is not None], [float(x) for x in b if x is not None]


def as_squash(m: Affine) -> tuple[list[float], list[float]] | None:
    """``(low, high)`` with ``low + (t + 1)(high − low)/2 = α t + β``, if exact and α > 0."""
    low, high = [], []
    for a, b in zip(m.alpha, m.beta, strict=True):
        lo, hi = exact_float(b - a), exact_float(b + a)
        if a <= 0 or lo is None or hi is None:
            return None
        low.append(lo)
        high.append(hi)
    return low, high
