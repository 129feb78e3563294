"""The model's right-hand side as fast closures over Python floats (for one-env stepping).

``abfcert.systems.simulate`` is the vectorised evaluator; stepping one gymnasium env through it
costs ~0.5 ms per call, so this module walks the *same* substituted sympy expressions
(:meth:`ModelSpec.substituted_exprs`) once into a tree of closures over :mod:`math` — no code
generation, no ``eval`` — and a test checks it against the vectorised evaluator.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import sympy

from abfcert.systems.language import symbol
from abfcert.systems.models import ModelSpec

Scalar = Callable[[Sequence[float]], float]

_UNARY: dict[type, Callable[[float], float]] = {
    sympy.sin: math.sin,
    sympy.cos: math.cos,
    sympy.tan: math.tan,
    sympy.atan: math.atan,
    sympy.exp: math.exp,
    sympy.log: math.log,
    sympy.tanh: math.tanh,
    sympy.Abs: abs,
}


def _compile(e: sympy.Basic, index: dict[sympy.Symbol, int]) -> Scalar:
    if isinstance(e, sympy.Symbol):
        i = index[e]
        return lambda x: x[i]
    if e.is_Number:
        c = float(e)  # type: ignore[arg-type]
        return lambda x: c
    if e is sympy.pi:
        return lambda x: math.pi
    parts = [_compile(a, index) for a in e.args]
    if isinstance(e, sympy.Add):
        return lambda x: sum(p(x) for p in parts)
    if isinstance(e, sympy.Mul):
        return lambda x: math.prod(p(x) for p in parts)
    if isinstance(e, sympy.Pow):
        base, power = parts
        return lambda x: base(x) ** power(x)
    if isinstance(e, sympy.Function) and type(e) in _UNARY:
        fn, (arg,) = _UNARY[type(e)], parts
        return lambda x: fn(arg(x))
    raise ValueError(f"unsupported expression node {type(e).__name__}")


def scalar_rhs(
    model: ModelSpec,
) -> Callable[[Sequence[float], Sequence[float], Sequence[float]], list[float]]:
    """``f(x, u, w)`` for one state (lists of floats), from the model's exact equations."""
    index = {symbol(n): i for i, n in enumerate(model.input_names)}
    fs = [_compile(e, index) for e in model.substituted_exprs()]

    def f(x: Sequence[float], u: Sequence[float], w: Sequence[float]) -> list[float]:
        z = [*x, *u, *w]
        return [g(z) for g in fs]

    return f


def rk4_scalar(
    f: Callable[[Sequence[float], Sequence[float], Sequence[float]], list[float]],
    x: Sequence[float],
    u: Sequence[float],
    w: Sequence[float],
    dt: float,
) -> list[float]:
    """One RK4 step with ``u`` and ``w`` held (the same scheme as
    :func:`abfcert.systems.simulate.rk4_step`)."""
    k1 = f(x, u, w)
    k2 = f([a + 0.5 * dt * b for a, b in zip(x, k1, strict=True)], u, w)
    k3 = f([a + 0.5 * dt * b for a, b in zip(x, k2, strict=True)], u, w)
    k4 = f([a + dt * b for a, b in zip(x, k3, strict=True)], u, w)
    return [
        a + (dt / 6.0) * (p + 2.0 * q + 2.0 * r + s)
        for a, p, q, r, s in zip(x, k1, k2, k3, k4, strict=True)
    ]
