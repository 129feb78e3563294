"""Built-in vehicle models as equation sets in path-error (Frenet) coordinates.

A :class:`ModelSpec` is data: named states, controls, disturbances, parameter values, and one
right-hand side per state written in the restricted language of :mod:`abfcert.systems.parser`
(parameters appear by name). The model is the ODE ``ẋ = f(x, u, w)``.

Sign conventions (shared by every model, the learner's environments and the cross-check):

- ``d_e`` is the signed lateral distance from the path, **positive to the left** of the path's
  direction of travel;
- ``kappa`` is the signed path curvature, **positive for a left turn** (centre of curvature on
  the left, at signed radius ``R = 1/kappa``);
- ``theta_e = ψ − ψ_path``: the vehicle's yaw minus the path tangent's angle, positive when the
  vehicle points to the left of the path.

Kinematic bicycle (rear axle reference, wheelbase L)::

    d_e'     = v sin θ_e
    theta_e' = v tan δ / L − κ v cos θ_e / (1 − κ d_e)
    v'       = a

Dynamic bicycle with lateral slip and linear tyres (centre of gravity reference)::

    d_e'     = v_x sin θ_e + v_y cos θ_e
    theta_e' = r − κ (v_x cos θ_e − v_y sin θ_e) / (1 − κ d_e)
    v_x'     = a − F_yf sin δ / m + v_y r
    v_y'     = (F_yf cos δ + F_yr) / m − v_x r
    r'       = (l_f F_yf cos δ − l_r F_yr) / I_z
    F_yf = −c_f α_f,   α_f = atan((v_y + l_f r) / v_x) − δ
    F_yr = −c_r α_r,   α_r = atan((v_y − l_r r) / v_x)

with the forces inlined so each right-hand side is one expression. Default parameters are the
ones the paper's authors published (L is recorded for the dynamic model although its equations
use l_f and l_r).

The certified model is :meth:`ModelSpec.substituted_exprs`: each parameter replaced by the exact
rational value of its binary64 float, so a certificate means the JSON number exactly.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import cast

import sympy

from abfcert.errors import InputError
from abfcert.interval.compiler import Program
from abfcert.systems.language import check_names, symbol, unsupported_part
from abfcert.systems.parser import parse_expression


def exact(value: float) -> sympy.Rational:
    """The exact rational value of a binary64 float."""
    p, q = float(value).as_integer_ratio()
    return sympy.Rational(p, q)


@dataclass(frozen=True)
class ModelSpec:
    """An ODE model ``ẋ = f(x, u, w)`` as named equation strings plus parameter values."""

    name: str
    states: tuple[str, ...]
    controls: tuple[str, ...]
    disturbances: tuple[str, ...]
    parameters: dict[str, float] = field(default_factory=dict)
    equations: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "states", tuple(self.states))
        object.__setattr__(self, "controls", tuple(self.controls))
        object.__setattr__(self, "disturbances", tuple(self.disturbances))
        object.__setattr__(self, "parameters", validate_parameters(self.parameters))
        object.__setattr__(self, "equations", dict(self.equations))
        names = self.all_names
        check_names(names, field=f"{self.name}.names")
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise InputError(f"names used twice: {', '.join(duplicates)}", field=self.name)
        if set(self.equations) != set(self.states):
            missing = sorted(set(self.states) - set(self.equations))
            extra = sorted(set(self.equations) - set(self.states))
            raise InputError(
                f"equations must be given for exactly the states (missing: {missing}, "
                f"not states: {extra})",
                field=f"{self.name}.equations",
            )
        self.substituted_exprs()  # parse errors and ill-defined parameter values surface here

    @property
    def input_names(self) -> tuple[str, ...]:
        """The evaluator's inputs, in order: states, controls, disturbances."""
        return self.states + self.controls + self.disturbances

    @property
    def all_names(self) -> tuple[str, ...]:
        return self.input_names + tuple(self.parameters)

    def derivative_exprs(self) -> tuple[sympy.Expr, ...]:
        """The right-hand sides in state order, parameters kept as symbols."""
        names = self.all_names
        return tuple(
            parse_expression(self.equations[s], names, field=f"{self.name}.equations.{s}")
            for s in self.states
        )

    def substituted_exprs(self) -> tuple[sympy.Expr, ...]:
        """The right-hand sides with every parameter replaced by its exact binary64 value."""
        values = {symbol(k): exact(v) for k, v in self.parameters.items()}
        out = []
        for s, e in zip(self.states, self.derivative_exprs(), strict=True):
            sub = cast(sympy.Expr, e.xreplace(values))
            problem = unsupported_part(sub)
            if problem is not None:
                raise InputError(
                    f"with the given parameter values: {problem}",
                    field=f"{self.name}.equations.{s}",
                )
            out.append(sub)
        return tuple(out)

    def program(self) -> Program:
        """An interval/point evaluator of the substituted right-hand sides over
        ``states + controls + disturbances``."""
        return Program(
            self.substituted_exprs(),
            [symbol(n) for n in self.input_names],
            contexts=[f"{self.name}.equations.{s}" for s in self.states],
        )


def validate_parameters(parameters: Mapping[str, float]) -> dict[str, float]:
    """Parameter values must be finite real numbers (bools refused); returned as floats."""
    out: dict[str, float] = {}
    for key, value in parameters.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InputError(f"must be a number, got {type(value).__name__}", field=str(key))
        as_float = float(value)
        if not math.isfinite(as_float):
            raise InputError(f"must be finite, got {value}", field=str(key))
        out[str(key)] = as_float
    return out


# ---------------------------------------------------------------------------- built-ins
KINEMATIC_EQUATIONS = {
    "d_e": "v*sin(theta_e)",
    "theta_e": "v*tan(delta)/L - kappa*v*cos(theta_e)/(1 - kappa*d_e)",
    "v": "a",
}

_F_YF = "(-c_f*(atan((v_y + l_f*r)/v_x) - delta))"
_F_YR = "(-c_r*atan((v_y - l_r*r)/v_x))"

DYNAMIC_EQUATIONS = {
    "d_e": "v_x*sin(theta_e) + v_y*cos(theta_e)",
    "theta_e": "r - kappa*(v_x*cos(theta_e) - v_y*sin(theta_e))/(1 - kappa*d_e)",
    "v_x": f"a - {_F_YF}*sin(delta)/m + v_y*r",
    "v_y": f"({_F_YF}*cos(delta) + {_F_YR})/m - v_x*r",
    "r": f"(l_f*{_F_YF}*cos(delta) - l_r*{_F_YR})/I_z",
}


def kinematic_bicycle(L: float = 2.9) -> ModelSpec:
    """Kinematic bicycle in Frenet coordinates (paper §III; wheelbase 2.9 m)."""
    return ModelSpec(
        name="kinematic_bicycle",
        states=("d_e", "theta_e", "v"),
        controls=("a", "delta"),
        disturbances=("kappa",),
        parameters={"L": L},
        equations=dict(KINEMATIC_EQUATIONS),
    )


def dynamic_bicycle(
    L: float = 4.35,
    m: float = 1600.0,
    I_z: float = 7500.0,
    l_f: float = 2.175,
    l_r: float = 2.175,
    c_f: float = 2e4,
    c_r: float = 2e4,
) -> ModelSpec:
    """Dynamic bicycle with lateral slip and linear tyres, in Frenet coordinates."""
    return ModelSpec(
        name="dynamic_bicycle",
        states=("d_e", "theta_e", "v_x", "v_y", "r"),
        controls=("a", "delta"),
        disturbances=("kappa",),
        parameters={"L": L, "m": m, "I_z": I_z, "l_f": l_f, "l_r": l_r, "c_f": c_f, "c_r": c_r},
        equations=dict(DYNAMIC_EQUATIONS),
    )


BUILTIN_MODELS: dict[str, Callable[..., ModelSpec]] = {
    "kinematic_bicycle": kinematic_bicycle,
    "dynamic_bicycle": dynamic_bicycle,
}


def default_parameters(name: str) -> dict[str, float]:
    """The built-in model's default parameter values."""
    return dict(get_model(name).parameters)


def get_model(name: str, parameters: Mapping[str, float] | None = None) -> ModelSpec:
    """A built-in model by name, with parameter overrides (unknown names refused)."""
    factory = BUILTIN_MODELS.get(name)
    if factory is None:
        known = ", ".join(sorted(BUILTIN_MODELS))
        raise InputError(f"unknown model {name!r} (built-in models: {known})", field="model")
    overrides = validate_parameters(parameters or {})
    defaults = factory().parameters
    unknown = sorted(set(overrides) - set(defaults))
    if unknown:
        raise InputError(
            f"unknown parameter(s) {', '.join(unknown)} for {name} "
            f"(parameters: {', '.join(defaults)})",
            field="parameters",
        )
    return factory(**overrides)
