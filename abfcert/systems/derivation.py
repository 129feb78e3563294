"""First-principles symbolic derivation of the path-error (Frenet) dynamics.

The vehicle moves in the plane with a Cartesian model: world-frame velocity ``(ẋ, ẏ)`` as a
function of the yaw ψ, and yaw rate ``ψ̇``. The path-error coordinates are defined by geometry
alone, for two paths:

- **straight**: the x axis. A point is ``(s, d)`` ↦ ``(s, d)``, the path angle is 0, so
  ``d_e = y`` and ``θ_e = ψ``.
- **circle** of signed radius ``R = 1/κ`` (centre on the left for ``R > 0``), centre ``(0, R)``.
  A point is ``(φ, d)`` ↦ ``centre + (R − d)·n(φ)`` with the radial unit vector
  ``n(φ) = (sin φ, −cos φ)``; the path tangent angle is φ and ``d`` is the offset to the left.

With ``q = (q₁, q₂)`` the path coordinates and ``P(q)`` the position map, the chain rule through
the Cartesian derivatives gives ``(ẋ, ẏ) = J_P(q) q̇``, so ``q̇ = J_P(q)⁻¹ (ẋ, ẏ)`` wherever
``det J_P ≠ 0`` (for the circle ``det J_P = R − d``, i.e. ``1 − κ d ≠ 0``), and
``θ̇_e = ψ̇ − d(path angle)/dt``. Everything is exact sympy algebra: after the half-angle
substitution t = tan(φ/2) the rates are rational functions, reduced by ``cancel``, and they
must not depend on the arc position (rotation invariance), which is asserted.

The body-frame rates (speed for the kinematic model; v_x, v_y, r for the dynamic model) are not
geometric: they are the textbook equations, built here in sympy directly (not parsed from
text), for comparison with a model's equations.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from typing import cast

import sympy

from abfcert.systems.language import symbol

Velocity = Callable[[sympy.Expr], tuple[sympy.Expr, sympy.Expr]]


@dataclass(frozen=True)
class CartesianModel:
    """Planar motion: world-frame velocity as a function of yaw, the yaw rate, and the
    body-frame rates of the remaining states."""

    velocity: Velocity
    yaw_rate: sympy.Expr
    body_rates: tuple[tuple[str, sympy.Expr], ...]


def _s(name: str) -> sympy.Expr:
    return cast(sympy.Expr, symbol(name))


def kinematic_cartesian() -> CartesianModel:
    """``ẋ = v cos ψ, ẏ = v sin ψ, ψ̇ = v tan δ / L, v̇ = a``."""
    v, delta, L, a = _s("v"), _s("delta"), _s("L"), _s("a")

    def velocity(psi: sympy.Expr) -> tuple[sympy.Expr, sympy.Expr]:
        return v * sympy.cos(psi), v * sympy.sin(psi)

    return CartesianModel(velocity, v * sympy.tan(delta) / L, (("v", a),))


def dynamic_cartesian() -> CartesianModel:
    """``ẋ = v_x cos ψ − v_y sin ψ, ẏ = v_x sin ψ + v_y cos ψ, ψ̇ = r`` and the body-frame
    equations with linear tyres (DESIGN.md "Systems")."""
    v_x, v_y, r = _s("v_x"), _s("v_y"), _s("r")
    a, delta = _s("a"), _s("delta")
    m, I_z, l_f, l_r, c_f, c_r = (_s(n) for n in ("m", "I_z", "l_f", "l_r", "c_f", "c_r"))
    alpha_f = sympy.atan((v_y + l_f * r) / v_x) - delta
    alpha_r = sympy.atan((v_y - l_r * r) / v_x)
    F_yf = -c_f * alpha_f
    F_yr = -c_r * alpha_r
    body = (
        ("v_x", a - F_yf * sympy.sin(delta) / m + v_y * r),
        ("v_y", (F_yf * sympy.cos(delta) + F_yr) / m - v_x * r),
        ("r", (l_f * F_yf * sympy.cos(delta) - l_r * F_yr) / I_z),
    )

    def velocity(psi: sympy.Expr) -> tuple[sympy.Expr, sympy.Expr]:
        return (
            v_x * sympy.cos(psi) - v_y * sympy.sin(psi),
            v_x * sympy.sin(psi) + v_y * sympy.cos(psi),
        )

    return CartesianModel(velocity, r, body)


CARTESIAN_MODELS: dict[str, Callable[[], CartesianModel]] = {
    "kinematic_bicycle": kinematic_cartesian,
    "dynamic_bicycle": dynamic_cartesian,
}


@dataclass(frozen=True)
class FrenetDerivation:
    """Derived ``ḋ_e`` and ``θ̇_e`` for the straight path, and for the circle both in the signed
    radius ``R`` and (substituting ``R = 1/κ``) in ``κ``."""

    straight: dict[str, sympy.Expr]
    circle_radius: dict[str, sympy.Expr]
    circle_curvature: dict[str, sympy.Expr]
    radius: sympy.Symbol


def _rational_in_half_angle(e: sympy.Expr, phi: sympy.Symbol, t: sympy.Symbol) -> sympy.Expr:
    """Expand sums of angles and substitute ``sin φ = 2t/(1+t²)``, ``cos φ = (1−t²)/(1+t²)``
    (t = tan(φ/2), every φ in (−π, π)), then cancel: a rational identity in t needs no
    trigonometric simplification, and a result free of t is independent of φ."""
    expanded = sympy.expand_trig(e)
    half = {
        sympy.sin(phi): 2 * t / (1 + t**2),
        sympy.cos(phi): (1 - t**2) / (1 + t**2),
    }
    return cast(sympy.Expr, sympy.cancel(expanded.xreplace(half)))


def _path_rates(
    model: CartesianModel,
    position: sympy.Matrix,
    coords: tuple[sympy.Symbol, sympy.Symbol],
    path_angle: sympy.Expr,
    offset: sympy.Symbol,
) -> dict[str, sympy.Expr]:
    """``ḋ`` and ``θ̇_e`` from ``q̇ = J_P⁻¹ (ẋ, ẏ)`` with ψ = path angle + θ_e."""
    theta = _s("theta_e")
    vx, vy = model.velocity(path_angle + theta)
    jac = position.jacobian(list(coords))
    q_dot = jac.LUsolve(sympy.Matrix([vx, vy]))
    rates = dict(zip(coords, (q_dot[0], q_dot[1]), strict=True))
    angle_rate = sum((sympy.diff(path_angle, c) * rates[c] for c in coords), sympy.Integer(0))
    arc = coords[0]
    t = sympy.Dummy("t", real=True)
    out = {
        "d_e": _rational_in_half_angle(rates[offset], arc, t),
        "theta_e": _rational_in_half_angle(model.yaw_rate - angle_rate, arc, t),
    }
    for name, e in out.items():
        stray = e.free_symbols & {arc, t}
        if stray:
            raise AssertionError(f"derived {name} still depends on the arc position: {e}")
    return out


@cache
def derive_frenet(model_name: str) -> FrenetDerivation:
    """The Frenet error dynamics of a built-in model, derived from its Cartesian model."""
    model = CARTESIAN_MODELS[model_name]()
    d = cast(sympy.Symbol, symbol("d_e"))
    s = sympy.Dummy("s", real=True)
    straight = _path_rates(model, sympy.Matrix([s, d]), (s, d), sympy.Integer(0), d)

    R = sympy.Dummy("R", real=True, nonzero=True)
    phi = sympy.Dummy("phi", real=True)
    radial = sympy.Matrix([sympy.sin(phi), -sympy.cos(phi)])
    position = sympy.Matrix([0, R]) + (R - d) * radial
    circle = _path_rates(model, position, (phi, d), phi, d)

    kappa = symbol("kappa")
    curvature = {
        k: cast(sympy.Expr, sympy.cancel(e.xreplace({R: 1 / kappa}))) for k, e in circle.items()
    }
    return FrenetDerivation(straight, circle, curvature, R)


def body_rates(model_name: str) -> dict[str, sympy.Expr]:
    """The textbook body-frame rates of a built-in model (parameters as symbols)."""
    return dict(CARTESIAN_MODELS[model_name]().body_rates)
