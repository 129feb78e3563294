"""Is RK4 at the env's Δt stable for the model's fast modes?

For the linearisation ẋ ≈ J x, one RK4 step multiplies each eigen-component by
``R(λΔt) = 1 + z + z²/2 + z³/6 + z⁴/24`` (z = λΔt); the step is stable when ``|R(z)| < 1`` for
every eigenvalue with negative real part (RK4's real stability interval is z ∈ (−2.785, 0)).

* :func:`lateral_eigenvalues`: the lateral modes of the dynamic bicycle, the (v_y, r) block
  of ∂f/∂x from the model's own symbolic equations (sympy), at v_y = r = 0, δ = 0, κ = 0 — for
  linear tyres and l_f c_f = l_r c_r two real eigenvalues ≈ −(c_f + c_r)/(m v_x) and
  −(l_f² c_f + l_r² c_r)/(I_z v_x), fastest at the lowest speed;
* :func:`closed_loop_eigenvalues`: the closed loop ẋ = f(x, sat(g(x, κ)), κ) at given states,
  by central finite differences (the policy is piecewise linear).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import sympy

from abfcert.learn.instance import Instance
from abfcert.systems.parser import symbol
from abfcert.systems.simulate import rhs


def rk4_amplification(z: np.ndarray) -> np.ndarray:
    """``|R(z)|`` of the classical Runge–Kutta method."""
    return np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)  # type: ignore[no-any-return]


def lateral_eigenvalues(
    instance: Instance, v_x: float, block: tuple[str, ...] = ("v_y", "r")
) -> np.ndarray:
    """Eigenvalues of the ``block`` of the symbolic Jacobian ∂f/∂x at v_x, every other
    state, control and κ at 0."""
    m = instance.model()
    exprs = dict(zip(m.states, m.substituted_exprs(), strict=True))
    at = {symbol(n): 0 for n in m.input_names}
    at[symbol(instance.speed)] = sympy.Rational(str(v_x))
    jac = [[float(sympy.diff(exprs[i], symbol(j)).subs(at)) for j in block] for i in block]
    return np.linalg.eigvals(np.array(jac))  # type: ignore[no-any-return]


def closed_loop_eigenvalues(
    instance: Instance,
    policy: Callable[[np.ndarray, np.ndarray], np.ndarray],
    x: np.ndarray,
    kappa: float = 0.0,
    h: float = 1e-6,
) -> np.ndarray:
    """Eigenvalues (rows) of the closed loop's Jacobian at each full state of ``x``."""
    f = rhs(instance.model())
    n = instance.n_states
    k = np.full((x.shape[0], 1), kappa)

    def g(z: np.ndarray) -> np.ndarray:
        return f(z, policy(z, k), k)

    jac = np.empty((x.shape[0], n, n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = h
        jac[:, :, i] = (g(x + e) - g(x - e)) / (2 * h)
    return np.linalg.eigvals(jac)  # type: ignore[no-any-return]
