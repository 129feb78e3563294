"""Independent numeric reference for the cross-check: Cartesian models and the exact geometric
projection onto a circular path, in plain numpy.

Nothing here uses the symbolic derivation or a model's equations. The vehicle is placed in the
plane at offset ``d`` to the left of a path point ``P₀ = 0`` whose tangent angle is ``φ₀`` and
whose radial unit vector is ``n₀ = (sin φ₀, −cos φ₀)`` (so ``X₀ = −d n₀``), with yaw
``ψ₀ = φ₀ + θ_e``. The path is the circle through ``P₀`` with centre ``C = −R n₀`` (``R = 1/κ``),
or the tangent line when ``κ = 0``.

The projection of a point ``X`` onto the path, written without cancellation and valid for every
κ (including 0) where ``1 − κ d > 0``:

- offset: ``κ d = 1 − |κ X + n₀|`` (since ``κ (X − C) = (1 − κ d) n(φ)``), rewritten as
  ``d = −(κ |X|² + 2 X·n₀) / (1 + |κ X + n₀|)``;
- arc angle from ``P₀``: ``Δφ = atan2(κ (n₀ × X), 1 + κ X·n₀)``, the signed angle from ``n₀``
  to ``κ X + n₀``.

The vehicle moves with its Cartesian velocity ``V`` and yaw rate ``ψ̇`` from the Cartesian model;
``ḋ`` and ``θ̇_e = ψ̇ − φ̇`` are the time derivatives of the projection along ``X₀ + tV``, by the
fourth-order central difference ``(g(−2h) − 8 g(−h) + 8 g(h) − g(2h)) / 12h`` (error
``h⁴/30 · g⁽⁵⁾``). Only the first derivative at t = 0 matters, and the straight motion has the
vehicle's exact velocity there, so this is the chain rule evaluated numerically.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]

TIME_STEP = 1e-3  # seconds; shrunk where the path is tight (see _time_step)
_MAX_ARC_FRACTION = 1e-4  # |V| h as a fraction of the distance to the centre of curvature


def kinematic_velocity(
    psi: Array, v: Array, delta: Array, wheelbase: float
) -> tuple[Array, Array, Array]:
    """Kinematic bicycle: ``(ẋ, ẏ, ψ̇) = (v cos ψ, v sin ψ, v tan δ / L)``."""
    return v * np.cos(psi), v * np.sin(psi), v * np.tan(delta) / wheelbase


def dynamic_velocity(psi: Array, v_x: Array, v_y: Array, r: Array) -> tuple[Array, Array, Array]:
    """Dynamic bicycle: body velocity ``(v_x, v_y)`` rotated by ψ, and ``ψ̇ = r``."""
    c, s = np.cos(psi), np.sin(psi)
    return v_x * c - v_y * s, v_x * s + v_y * c, r


def dynamic_body_rates(
    v_x: Array,
    v_y: Array,
    r: Array,
    a: Array,
    delta: Array,
    p: dict[str, float],
) -> dict[str, Array]:
    """Textbook body-frame rates with linear tyres: ``F_yf = −c_f α_f``, ``F_yr = −c_r α_r``,
    ``α_f = atan((v_y + l_f r)/v_x) − δ``, ``α_r = atan((v_y − l_r r)/v_x)``."""
    alpha_f = np.arctan((v_y + p["l_f"] * r) / v_x) - delta
    alpha_r = np.arctan((v_y - p["l_r"] * r) / v_x)
    f_yf = -p["c_f"] * alpha_f
    f_yr = -p["c_r"] * alpha_r
    return {
        "v_x": a - f_yf * np.sin(delta) / p["m"] + v_y * r,
        "v_y": (f_yf * np.cos(delta) + f_yr) / p["m"] - v_x * r,
        "r": (p["l_f"] * f_yf * np.cos(delta) - p["l_r"] * f_yr) / p["I_z"],
    }


def project(x: Array, y: Array, kappa: Array, n0x: Array, n0y: Array) -> tuple[Array, Array]:
    """Offset ``d`` and arc angle ``Δφ`` (from ``P₀``) of the point ``(x, y)``."""
    wx, wy = kappa * x + n0x, kappa * y + n0y
    dot = x * n0x + y * n0y
    offset = -(kappa * (x * x + y * y) + 2.0 * dot) / (1.0 + np.hypot(wx, wy))
    angle = np.arctan2(kappa * (n0x * y - n0y * x), 1.0 + kappa * dot)
    return offset, angle


def _time_step(speed: Array, d: Array, kappa: Array) -> Array:
    """h ≤ TIME_STEP with ``|V| h`` at most a 1e-4 fraction of the distance to the centre
    ``|R − d| = (1 − κ d)/|κ|``, so the truncation error stays negligible on tight paths."""
    with np.errstate(divide="ignore"):
        distance = np.where(kappa == 0.0, np.inf, (1.0 - kappa * d) / np.abs(kappa))
        limit = _MAX_ARC_FRACTION * distance / np.maximum(speed, 1e-300)
    return np.minimum(TIME_STEP, limit)


def frenet_rates(
    d: Array,
    theta: Array,
    kappa: Array,
    phi0: Array,
    velocity: tuple[Array, Array, Array],
) -> tuple[Array, Array]:
    """``(ḋ_e, θ̇_e)`` of a vehicle at Frenet state ``(d, θ_e)`` on the path through ``P₀``
    with tangent angle ``φ₀`` and curvature κ, moving with ``(ẋ, ẏ, ψ̇) = velocity``."""
    vx, vy, yaw_rate = velocity
    if np.any(1.0 - kappa * d <= 0.0):
        raise ValueError("the vehicle must be on the path's side of the centre (1 - kappa*d > 0)")
    n0x, n0y = np.sin(phi0), -np.cos(phi0)
    x0, y0 = -d * n0x, -d * n0y
    h = _time_step(np.hypot(vx, vy), d, kappa)
    weights = {-2: 1.0, -1: -8.0, 1: 8.0, 2: -1.0}
    d_rate = np.zeros_like(d)
    angle_rate = np.zeros_like(d)
    for k, w in weights.items():
        offset, angle = project(x0 + k * h * vx, y0 + k * h * vy, kappa, n0x, n0y)
        d_rate += w * offset
        angle_rate += w * angle
    d_rate /= 12.0 * h
    angle_rate /= 12.0 * h
    return d_rate, yaw_rate - angle_rate
