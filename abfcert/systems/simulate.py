"""Vectorised numpy simulation of a model (for environments, drivers and tests, never proofs).

The right-hand side is the model's compiled :class:`~abfcert.interval.Program` evaluated in
plain float64, so simulation and certification use one and the same equations.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from abfcert.systems.models import ModelSpec

Array = npt.NDArray[np.float64]
Rhs = Callable[[Array, Array, Array], Array]


def rhs(model: ModelSpec) -> Rhs:
    """``f(x, u, w)`` for row-stacked states ``x`` (N, n), controls ``u`` (N, m) and
    disturbances ``w`` (N, k); rows of ``u`` and ``w`` may also be a single row (1, ·)."""
    program = model.program()
    n, m, k = len(model.states), len(model.controls), len(model.disturbances)

    def f(x: Array, u: Array, w: Array) -> Array:
        xs, us, ws = _columns(x, n, "x"), _columns(u, m, "u"), _columns(w, k, "w")
        rows = np.broadcast_shapes(xs.shape[:1], us.shape[:1], ws.shape[:1])
        inputs = [xs[:, i] for i in range(n)] + [us[:, j] for j in range(m)]
        inputs += [ws[:, j] for j in range(k)]
        values = program.evaluate_point([np.broadcast_to(c, rows) for c in inputs])
        return np.stack(values, axis=1) if values else np.zeros((*rows, 0))

    return f


def _columns(a: Array, width: int, name: str) -> Array:
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != width:
        raise ValueError(f"{name} must have shape (N, {width}), got {arr.shape}")
    return arr


def rk4_step(f: Rhs, x: Array, u: Array, w: Array, dt: float) -> Array:
    """One classical Runge–Kutta step of ``ẋ = f(x, u, w)`` with ``u`` and ``w`` held over
    the step (zero-order hold):

    ``k1 = f(x)``, ``k2 = f(x + dt/2 k1)``, ``k3 = f(x + dt/2 k2)``, ``k4 = f(x + dt k3)``,
    ``x⁺ = x + dt/6 (k1 + 2 k2 + 2 k3 + k4)``; local error O(dt⁵), global O(dt⁴)."""
    k1 = f(x, u, w)
    k2 = f(x + 0.5 * dt * k1, u, w)
    k3 = f(x + 0.5 * dt * k2, u, w)
    k4 = f(x + dt * k3, u, w)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
