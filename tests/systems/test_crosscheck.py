"""The symbolic cross-check: it passes on the built-ins and fails loudly on wrong copies."""

from __future__ import annotations

import json

import numpy as np
import pytest
import sympy

from abfcert.errors import InputError
from abfcert.systems import crosscheck
from abfcert.systems.crosscheck import CrossCheckResult, cross_check, reference_rates
from abfcert.systems.derivation import derive_frenet
from abfcert.systems.language import symbol
from abfcert.systems.models import DYNAMIC_EQUATIONS, KINEMATIC_EQUATIONS, get_model
from abfcert.systems.printer import to_text

FAST = 2000  # points for the wrong-model tests; the defaults run in the passing tests


def run(model: str, equations: dict[str, str], **kw: object) -> CrossCheckResult:
    return cross_check(model, equations, get_model(model).parameters, **kw)  # type: ignore[arg-type]


def failed_states(result: CrossCheckResult) -> set[str]:
    return {c.name.split(": ", 1)[1] for c in result.failures()}


def failed_checks(result: CrossCheckResult, state: str) -> set[str]:
    return {c.name.split(": ", 1)[0] for c in result.failures() if c.name.endswith(": " + state)}


@pytest.mark.parametrize("model", ["kinematic_bicycle", "dynamic_bicycle"])
def test_builtins_pass(model: str) -> None:
    spec = get_model(model)
    result = run(model, spec.equations)
    assert result.passed, [c.to_dict() for c in result.failures()]
    assert result.points == 10_000 and result.seed == 0
    names = [c.name for c in result.checks]
    for state in spec.states:
        assert f"numeric: {state}" in names
        assert f"jacobian: {state}" in names
    for state in ("d_e", "theta_e"):
        assert f"symbolic straight path: {state}" in names
        assert f"symbolic circle (kappa = 1/R): {state}" in names
        assert f"symbolic circle (kappa): {state}" in names
    body = {"kinematic_bicycle": ["v"], "dynamic_bicycle": ["v_x", "v_y", "r"]}[model]
    assert all(f"symbolic body frame: {s}" in names for s in body)
    payload = json.dumps(result.to_dict(), allow_nan=False)
    assert json.loads(payload)["passed"] is True
    numeric = [c for c in result.checks if c.name.startswith("numeric")]
    assert all(c.max_rel_error is not None and c.max_rel_error < 1e-11 for c in numeric)


def test_derivation_is_first_principles() -> None:
    """The derived equations are the textbook ones, and independent of the arc position."""
    d, th, v, delta, L, kappa = (symbol(n) for n in ("d_e", "theta_e", "v", "delta", "L", "kappa"))
    derivation = derive_frenet("kinematic_bicycle")
    expected = v * sympy.tan(delta) / L - kappa * v * sympy.cos(th) / (1 - kappa * d)
    assert sympy.simplify(derivation.circle_curvature["theta_e"] - expected) == 0
    assert derivation.straight == {"d_e": v * sympy.sin(th), "theta_e": v * sympy.tan(delta) / L}
    R = derivation.radius
    assert sympy.simplify(derivation.circle_radius["theta_e"].subs(R, 1 / kappa) - expected) == 0


@pytest.mark.parametrize(
    ("model", "state", "text"),
    [
        (
            "kinematic_bicycle",
            "theta_e",
            "v*tan(delta)/L + kappa*v*cos(theta_e)/(1 - kappa*d_e)",
        ),
        ("kinematic_bicycle", "theta_e", "v*tan(delta)/L - kappa*v*cos(theta_e)"),
        ("kinematic_bicycle", "d_e", "v*cos(theta_e)"),
        ("kinematic_bicycle", "v", "a + 0.001*v"),
        (
            "dynamic_bicycle",
            "v_y",
            DYNAMIC_EQUATIONS["v_y"].replace("- v_x*r", "+ v_x*r"),
        ),
        (
            "dynamic_bicycle",
            "theta_e",
            "r - kappa*(v_x*cos(theta_e) + v_y*sin(theta_e))/(1 - kappa*d_e)",
        ),
    ],
)
def test_wrong_models_fail_naming_the_state(model: str, state: str, text: str) -> None:
    spec = get_model(model)
    equations = dict(spec.equations)
    assert equations[state] != text
    equations[state] = text
    result = run(model, equations, points=FAST)
    assert not result.passed
    assert failed_states(result) == {state}, [c.to_dict() for c in result.failures()]
    assert "numeric" in failed_checks(result, state)
    numeric = next(c for c in result.checks if c.name == f"numeric: {state}")
    assert "geometry gives" in numeric.detail and "at d_e=" in numeric.detail
    json.dumps(result.to_dict(), allow_nan=False)


def test_missing_curvature_factor_is_caught_numerically() -> None:
    """Dropping 1/(1 - κ d_e) changes θ_e' by about κ² d_e v: small, but far above tolerance."""
    equations = dict(KINEMATIC_EQUATIONS)
    equations["theta_e"] = "v*tan(delta)/L - kappa*v*cos(theta_e)"
    result = run("kinematic_bicycle", equations, points=FAST)
    item = next(c for c in result.checks if c.name == "numeric: theta_e")
    assert not item.passed
    assert item.max_abs_error is not None and 1e-4 < item.max_abs_error < 1e-2


def test_tiny_tampering_is_caught_symbolically() -> None:
    equations = dict(KINEMATIC_EQUATIONS)
    equations["d_e"] = "v*sin(theta_e) + 1e-13*v"
    result = run("kinematic_bicycle", equations, points=FAST)
    assert failed_states(result) == {"d_e"}
    assert failed_checks(result, "d_e") == {
        "symbolic straight path",
        "symbolic circle (kappa = 1/R)",
        "symbolic circle (kappa)",
    }


def test_parameters_must_mean_the_json_float() -> None:
    """Embedding the exact binary value of L passes; the decimal 2.9 is a different model."""
    equations = dict(KINEMATIC_EQUATIONS)
    L = to_text(get_model("kinematic_bicycle").substituted_exprs()[1])
    equations["theta_e"] = L
    assert run("kinematic_bicycle", equations, points=FAST).passed
    equations["theta_e"] = KINEMATIC_EQUATIONS["theta_e"].replace("/L", "/2.9")
    result = run("kinematic_bicycle", equations, points=FAST)
    assert failed_states(result) == {"theta_e"}
    assert "numeric" not in failed_checks(result, "theta_e")


def test_other_parameters_are_checked_as_given() -> None:
    spec = get_model("dynamic_bicycle", {"m": 1200.0, "c_f": 3e4})
    result = cross_check("dynamic_bicycle", spec.equations, spec.parameters, points=FAST)
    assert result.passed
    equations = dict(DYNAMIC_EQUATIONS)
    equations["r"] = equations["r"].replace("/I_z", "/7500")
    result = cross_check("dynamic_bicycle", equations, {"I_z": 7000.0}, points=FAST)
    assert failed_states(result) == {"r"}


def test_parse_problems_are_items_not_exceptions() -> None:
    equations: dict[str, str] = dict(KINEMATIC_EQUATIONS)
    equations["d_e"] = "__import__('os').system('true')"
    del equations["v"]
    equations["speed"] = "a"
    result = run("kinematic_bicycle", equations, points=FAST)
    assert not result.passed
    names = {c.name for c in result.failures()}
    assert {"parse: d_e", "parse: v", "parse: speed"} <= names
    assert failed_states(result) == {"d_e", "v", "speed"}


def test_non_smooth_equation_fails_the_jacobian_check() -> None:
    equations = dict(KINEMATIC_EQUATIONS)
    equations["d_e"] = "v*sin(abs(theta_e))"
    result = run("kinematic_bicycle", equations, points=FAST)
    assert "jacobian" in failed_checks(result, "d_e")


def test_jacobian_bound_is_tight(monkeypatch: pytest.MonkeyPatch) -> None:
    """The forward-difference error really is the second-order term: halve the allowance
    below δ/2·max|f''| and the check fails."""
    monkeypatch.setattr(crosscheck, "TAYLOR_FACTOR", 0.5)
    result = run("kinematic_bicycle", dict(KINEMATIC_EQUATIONS), points=FAST)
    assert "jacobian" in failed_checks(result, "theta_e")
    assert "numeric" not in failed_checks(result, "theta_e")


def test_reference_is_independent_of_the_equations() -> None:
    """The geometric reference matches a hand computation on a sharp left turn."""
    model = get_model("kinematic_bicycle")
    n = 5
    sample = {
        "d_e": np.full(n, 1.0),
        "theta_e": np.full(n, 0.3),
        "v": np.full(n, 20.0),
        "a": np.zeros(n),
        "delta": np.full(n, 0.1),
        "kappa": np.full(n, 0.2),
        "phi0": np.linspace(-3.0, 3.0, n),
    }
    rates = reference_rates(model, sample)
    theta_dot = 20.0 * np.tan(0.1) / 2.9 - 0.2 * 20.0 * np.cos(0.3) / (1 - 0.2)
    np.testing.assert_allclose(rates["d_e"], 20.0 * np.sin(0.3), rtol=1e-10)
    np.testing.assert_allclose(rates["theta_e"], theta_dot, rtol=1e-10)


def test_deterministic_for_a_seed() -> None:
    equations = dict(KINEMATIC_EQUATIONS)
    a = run("kinematic_bicycle", equations, points=500, seed=3).to_dict()
    b = run("kinematic_bicycle", equations, points=500, seed=3).to_dict()
    assert a == b


def test_input_errors() -> None:
    equations = dict(KINEMATIC_EQUATIONS)
    with pytest.raises(InputError, match="unknown model"):
        cross_check("unicycle", equations, {})
    with pytest.raises(InputError, match="unknown parameter"):
        cross_check("kinematic_bicycle", equations, {"wheelbase": 2.0})
    with pytest.raises(InputError, match="not a state"):
        cross_check("kinematic_bicycle", equations, {}, domain={"x": (0.0, 1.0)})
    with pytest.raises(InputError, match="centre of curvature"):
        cross_check("kinematic_bicycle", equations, {}, domain={"kappa": (-0.5, 0.5)})
    with pytest.raises(InputError, match="lo <= hi"):
        cross_check("kinematic_bicycle", equations, {}, domain={"v": (3.0, 1.0)})
    with pytest.raises(InputError, match="v_x"):
        cross_check("dynamic_bicycle", dict(DYNAMIC_EQUATIONS), {}, domain={"v_x": (-1.0, 1.0)})
    with pytest.raises(InputError, match="points"):
        cross_check("kinematic_bicycle", equations, {}, points=0)
    with pytest.raises(InputError, match="fd_step"):
        cross_check("kinematic_bicycle", equations, {}, fd_step=0.0)


def test_tight_custom_domain_passes() -> None:
    domain = {"kappa": (-0.25, 0.25), "d_e": (-3.5, 3.5), "v": (0.0, 40.0)}
    result = run("kinematic_bicycle", dict(KINEMATIC_EQUATIONS), points=FAST, domain=domain)
    assert result.passed, [c.to_dict() for c in result.failures()]
