"""Built-in models, their exact parameters, the numpy right-hand side and RK4."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import sympy

from abfcert.errors import InputError
from abfcert.systems.language import symbol
from abfcert.systems.models import (
    ModelSpec,
    dynamic_bicycle,
    exact,
    get_model,
    kinematic_bicycle,
)
from abfcert.systems.simulate import rhs, rk4_step


def test_defaults_are_the_published_parameters() -> None:
    assert kinematic_bicycle().parameters == {"L": 2.9}
    assert dynamic_bicycle().parameters == {
        "L": 4.35,
        "m": 1600.0,
        "I_z": 7500.0,
        "l_f": 2.175,
        "l_r": 2.175,
        "c_f": 20000.0,
        "c_r": 20000.0,
    }
    model = get_model("dynamic_bicycle")
    assert model.states == ("d_e", "theta_e", "v_x", "v_y", "r")
    assert model.input_names == ("d_e", "theta_e", "v_x", "v_y", "r", "a", "delta", "kappa")


def test_overrides_and_refusals() -> None:
    assert get_model("kinematic_bicycle", {"L": 3}).parameters == {"L": 3.0}
    with pytest.raises(InputError, match="unknown model"):
        get_model("unicycle")
    with pytest.raises(InputError, match="unknown parameter"):
        get_model("kinematic_bicycle", {"wheelbase": 3.0})
    for bad in (math.inf, math.nan, True, "3"):
        with pytest.raises(InputError):
            get_model("kinematic_bicycle", {"L": bad})  # type: ignore[dict-item]
    with pytest.raises(InputError, match="infinite or undefined"):
        get_model("kinematic_bicycle", {"L": 0.0})


def test_modelspec_validation() -> None:
    base = kinematic_bicycle()
    with pytest.raises(InputError, match="missing"):
        ModelSpec("m", base.states, base.controls, base.disturbances, base.parameters, {})
    with pytest.raises(InputError, match="twice"):
        ModelSpec("m", ("x",), ("x",), (), {}, {"x": "1"})
    with pytest.raises(InputError, match="unknown name"):
        ModelSpec("m", ("x",), ("u",), (), {}, {"x": "u + w"})


def test_parameters_substitute_as_exact_binary64() -> None:
    model = kinematic_bicycle()
    theta_rhs = model.substituted_exprs()[1]
    L = sympy.Rational(*(2.9).as_integer_ratio())
    assert exact(2.9) == L
    assert sympy.Rational(29, 10) != L
    v, delta = symbol("v"), symbol("delta")
    assert theta_rhs.xreplace({symbol("kappa"): 0}) == v * sympy.tan(delta) / L
    assert not any(isinstance(a, sympy.Float) for a in sympy.preorder_traversal(theta_rhs))
    assert symbol("L") in model.derivative_exprs()[1].free_symbols


def test_program_side_conditions_name_the_equation() -> None:
    conditions = kinematic_bicycle().program().side_conditions
    described = [c.describe() for c in conditions]
    assert any("kinematic_bicycle.equations.theta_e" in d and "kappa" in d for d in described)
    assert any(c.kind == "no_tan_pole" for c in conditions)
    kinds = {c.kind for c in dynamic_bicycle().program().side_conditions}
    assert "nonzero" in kinds  # v_x under atan((v_y ± l r)/v_x)


def test_kinematic_rhs_hand_values() -> None:
    f = rhs(kinematic_bicycle())
    x = np.array([[0.5, 0.2, 30.0], [0.0, 0.0, 10.0]])
    u = np.array([[1.5, 0.1], [-2.0, 0.0]])
    w = np.array([[0.01], [0.0]])
    out = f(x, u, w)
    L = 2.9
    expected0 = [
        30.0 * math.sin(0.2),
        30.0 * math.tan(0.1) / L - 0.01 * 30.0 * math.cos(0.2) / (1 - 0.01 * 0.5),
        1.5,
    ]
    np.testing.assert_allclose(out[0], expected0, rtol=1e-14)
    np.testing.assert_array_equal(out[1], [0.0, 0.0, -2.0])  # on the path, straight, braking


def test_dynamic_rhs_hand_values() -> None:
    p = dynamic_bicycle().parameters
    f = rhs(dynamic_bicycle())
    d, th, vx, vy, r, a, de, k = 0.3, -0.1, 10.0, 0.5, 0.2, 1.0, 0.05, -0.005
    out = f(np.array([[d, th, vx, vy, r]]), np.array([[a, de]]), np.array([[k]]))[0]
    alpha_f = math.atan((vy + p["l_f"] * r) / vx) - de
    alpha_r = math.atan((vy - p["l_r"] * r) / vx)
    fyf, fyr = -p["c_f"] * alpha_f, -p["c_r"] * alpha_r
    expected = [
        vx * math.sin(th) + vy * math.cos(th),
        r - k * (vx * math.cos(th) - vy * math.sin(th)) / (1 - k * d),
        a - fyf * math.sin(de) / p["m"] + vy * r,
        (fyf * math.cos(de) + fyr) / p["m"] - vx * r,
        (p["l_f"] * fyf * math.cos(de) - p["l_r"] * fyr) / p["I_z"],
    ]
    np.testing.assert_allclose(out, expected, rtol=1e-13, atol=1e-15)


def test_rhs_broadcasts_single_rows_and_checks_shapes() -> None:
    f = rhs(kinematic_bicycle())
    x = np.tile([0.0, 0.0, 20.0], (4, 1))
    out = f(x, np.array([[0.0, 0.0]]), np.array([[0.0]]))
    assert out.shape == (4, 3)
    with pytest.raises(ValueError, match="shape"):
        f(np.zeros((4, 2)), np.zeros((4, 2)), np.zeros((4, 1)))


def _circle_error(dt: float) -> float:
    """Straight path, constant steering: θ_e = θ₀ + ωt, d_e = d₀ − (v/ω)(cos θ_e − cos θ₀)."""
    f = rhs(kinematic_bicycle())
    v, delta, theta0, d0, T = 20.0, 0.3, 0.1, 0.5, 1.0
    omega = v * math.tan(delta) / 2.9
    x = np.array([[d0, theta0, v]])
    u = np.array([[0.0, delta]])
    w = np.array([[0.0]])
    for _ in range(round(T / dt)):
        x = rk4_step(f, x, u, w, dt)
    exact_d = d0 - (v / omega) * (math.cos(theta0 + omega * T) - math.cos(theta0))
    exact_theta = theta0 + omega * T
    return float(np.max(np.abs(x[0] - [exact_d, exact_theta, v])))


def test_rk4_is_fourth_order() -> None:
    errors = [_circle_error(dt) for dt in (0.1, 0.05, 0.025)]
    orders = [math.log2(a / b) for a, b in itertools.pairwise(errors)]
    assert all(3.8 < p < 4.2 for p in orders), (errors, orders)
    assert errors[-1] < 1e-5
