"""The symbolic cross-check of a built-in model's equations, as a candidate embeds them.

``cross_check`` takes the equation strings **as given** (a candidate carries its own copy; a
tampered copy must fail) and the parameter values, and runs independent checks:

1. **symbolic** (a proof): for each Frenet state, the given right-hand side minus the one
   derived from the Cartesian model (:mod:`abfcert.systems.derivation`) simplifies to 0 —
   on the straight path (given with κ = 0), on the circle with κ = 1/R substituted into the
   given equation, and with κ symbolic (derived with R = 1/κ). The body-frame states (``v``;
   ``v_x, v_y, r``) must equal their textbook forms. Parameters are replaced on both sides by
   their exact binary64 values, so the proof is about the model that is certified.
2. **numeric**: at random points of domain × controls × disturbances (and a random arc
   position), the given equations (evaluated by ``Program.evaluate_point``) against the
   geometric reference of :mod:`abfcert.systems.reference`, which shares no code with (1).
   The error is normalised per state: ``|given − ref| / (|ref| + max|ref|)``. The reference is
   accurate to ~1e-13 on the default boxes and ~1e-11 on tight paths (|κ| ≤ 0.3), float
   evaluation of the equations to ~1e-15, so a tolerance of 1e-8 leaves three orders of
   margin while any change larger than 1e-8 of a state's rate scale is caught; smaller changes
   are the symbolic proof's to catch.
3. **Jacobian**: the symbolic Jacobian ∂f_i/∂x_j of the given equations against the forward
   difference ``(f(a + δ e_j) − f(a))/δ`` that the sampled mode uses, at the same points. By
   Taylor, the difference is ``δ/2 · ∂²f_i/∂x_j²(ξ)`` plus rounding; it must lie within
   ``2 · δ/2 · M_ij + 16 ε (F_i + A_j J_ij)/δ`` with ``M_ij`` the largest |∂²f_i/∂x_j²| at the
   points and their shifted copies (computed symbolically), ``F_i`` the largest |f_i|, ``A_j``
   the largest |a_j| (the step's own rounding) and ``J_ij`` the largest |∂f_i/∂x_j|.

A wrong model never raises: the result has ``passed=False`` and items naming the check and the
state. Unknown models, parameters, domain names or settings raise :class:`InputError`. The
symbolic proof of a state is only attempted when the numeric check of that state passed (a
numerically nonzero difference cannot simplify to 0, and simplifying hostile text can be slow).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import numpy.typing as npt
import sympy

from abfcert.errors import ExpressionError, InputError
from abfcert.interval.compiler import Program
from abfcert.systems import reference
from abfcert.systems.derivation import body_rates, derive_frenet
from abfcert.systems.language import symbol, unsupported_part
from abfcert.systems.models import ModelSpec, exact, get_model
from abfcert.systems.parser import parse_expression

Array = npt.NDArray[np.float64]

NUMERIC_TOLERANCE = 1e-8
TAYLOR_FACTOR = 2.0
ROUNDING_FACTOR = 16.0
_EPS = float(np.finfo(np.float64).eps)

DEFAULT_DOMAINS: dict[str, dict[str, tuple[float, float]]] = {
    "kinematic_bicycle": {
        "d_e": (-3.0, 3.0),
        "theta_e": (-1.0, 1.0),
        "v": (24.0, 36.0),
        "a": (-3.0, 3.0),
        "delta": (-0.5, 0.5),
        "kappa": (-0.01, 0.01),
    },
    "dynamic_bicycle": {
        "d_e": (-3.0, 3.0),
        "theta_e": (-1.0, 1.0),
        "v_x": (5.0, 15.0),
        "v_y": (-2.0, 2.0),
        "r": (-1.0, 1.0),
        "a": (-3.0, 3.0),
        "delta": (-0.5, 0.5),
        "kappa": (-0.01, 0.01),
    },
}
FRENET_STATES = ("d_e", "theta_e")


# ---------------------------------------------------------------------------- results
def _json_float(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


@dataclass(frozen=True)
class CrossCheckItem:
    """One check on one state; ``name`` is ``"<check>: <state>"``."""

    name: str
    passed: bool
    detail: str
    max_abs_error: float | None = None
    max_rel_error: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "passed": self.passed,
            "detail": self.detail,
            "max_abs_error": _json_float(self.max_abs_error),
            "max_rel_error": _json_float(self.max_rel_error),
        }


@dataclass(frozen=True)
class CrossCheckResult:
    """All checks of one model; ``passed`` only if every item passed."""

    model: str
    passed: bool
    checks: tuple[CrossCheckItem, ...]
    points: int
    seed: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "model": self.model,
            "passed": self.passed,
            "points": self.points,
            "seed": self.seed,
            "checks": [c.to_dict() for c in self.checks],
        }

    def failures(self) -> tuple[CrossCheckItem, ...]:
        return tuple(c for c in self.checks if not c.passed)


# ---------------------------------------------------------------------------- entry point
def cross_check(
    model_name: str,
    equations: Mapping[str, str],
    parameters: Mapping[str, float],
    *,
    domain: Mapping[str, tuple[float, float]] | None = None,
    points: int = 10_000,
    seed: int = 0,
    fd_step: float = 1e-3,
) -> CrossCheckResult:
    """Cross-check ``equations`` (state → right-hand side text, parameters by name or as
    numbers) of the built-in model ``model_name`` against a first-principles derivation.

    ``parameters`` override the model's defaults (a parameter left out keeps its default).
    ``domain`` overrides boxes of :data:`DEFAULT_DOMAINS`; ``points`` random points are drawn
    with ``seed`` (plus ``points // 10 + 1`` on a straight path); ``fd_step`` is the δ of the
    forward differences in the Jacobian check."""
    model = get_model(model_name, parameters)
    box = _domain(model, domain)
    if isinstance(points, bool) or not isinstance(points, int) or points < 1:
        raise InputError(f"points must be a positive integer, got {points!r}", field="points")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}", field="seed")
    if not (isinstance(fd_step, int | float) and math.isfinite(fd_step) and fd_step > 0):
        raise InputError(f"fd_step must be a positive number, got {fd_step!r}", field="fd_step")

    given, items = _parse_given(model, equations)
    sample = _sample(box, points, seed)
    numeric = _numeric_items(model, given, sample)
    items += numeric
    numeric_ok = {i.name.split(": ", 1)[1] for i in numeric if i.passed}
    items += _symbolic_items(model, given, numeric_ok)
    items += _jacobian_items(model, given, sample, float(fd_step))
    return CrossCheckResult(
        model=model.name,
        passed=all(i.passed for i in items),
        checks=tuple(items),
        points=points,
        seed=seed,
    )


# ---------------------------------------------------------------------------- inputs
def _domain(
    model: ModelSpec, overrides: Mapping[str, tuple[float, float]] | None
) -> dict[str, tuple[float, float]]:
    """The default box of the model with overrides; it must keep the model well defined."""
    box = dict(DEFAULT_DOMAINS[model.name])
    for key, value in (overrides or {}).items():
        if key not in box:
            raise InputError(
                f"{key!r} is not a state, control or disturbance of {model.name}", field="domain"
            )
        try:
            lo, hi = (float(v) for v in value)
        except (TypeError, ValueError):
            raise InputError(f"{key} must be a pair (lo, hi)", field="domain") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise InputError(f"{key} must be finite with lo <= hi, got {value}", field="domain")
        box[key] = (lo, hi)
    k = max(abs(v) for v in box["kappa"])
    d = max(abs(v) for v in box["d_e"])
    if k * d >= 1.0:
        raise InputError(
            "|kappa| * |d_e| must stay below 1 (the centre of curvature)", field="domain"
        )
    if max(abs(v) for v in box["delta"]) >= math.pi / 2:
        raise InputError("|delta| must stay below pi/2", field="domain")
    if "v_x" in box and box["v_x"][0] <= 0.0 <= box["v_x"][1]:
        raise InputError("v_x must not reach 0 (the slip angles divide by it)", field="domain")
    return box


def _parse_given(
    model: ModelSpec, equations: Mapping[str, str]
) -> tuple[dict[str, sympy.Expr], list[CrossCheckItem]]:
    """Parse the given equations with the model's names and substitute the exact parameter
    values; every problem is a failed item naming the state."""
    values = {symbol(k): exact(v) for k, v in model.parameters.items()}
    given: dict[str, sympy.Expr] = {}
    items: list[CrossCheckItem] = []
    for key in equations:
        if key not in model.states:
            items.append(CrossCheckItem(f"parse: {key}", False, f"not a state of {model.name}"))
    for state in model.states:
        if state not in equations:
            items.append(CrossCheckItem(f"parse: {state}", False, "no equation given"))
            continue
        try:
            expr = parse_expression(equations[state], model.all_names, field=state)
            sub = cast(sympy.Expr, expr.xreplace(values))
            problem = unsupported_part(sub)
            if problem is not None:
                raise ExpressionError(problem, field=state)
        except ExpressionError as exc:
            items.append(CrossCheckItem(f"parse: {state}", False, exc.one_line()))
            continue
        given[state] = sub
    return given, items


def _sample(box: Mapping[str, tuple[float, float]], points: int, seed: int) -> dict[str, Array]:
    """``points`` uniform random points of the box, plus ``points // 10 + 1`` more on a
    straight path (κ = 0 exactly), each with a random arc position ``phi0``."""
    rng = np.random.default_rng(seed)
    extra = points // 10 + 1
    total = points + extra
    sample = {k: rng.uniform(lo, hi, total) for k, (lo, hi) in box.items()}
    sample["kappa"][points:] = 0.0
    sample["phi0"] = rng.uniform(-math.pi, math.pi, total)
    return sample


def _program(model: ModelSpec, exprs: list[sympy.Expr]) -> Program:
    return Program(exprs, [symbol(n) for n in model.input_names])


def _inputs(model: ModelSpec, sample: Mapping[str, Array]) -> list[Array]:
    return [sample[n] for n in model.input_names]


# ---------------------------------------------------------------------------- numeric
def reference_rates(model: ModelSpec, sample: Mapping[str, Array]) -> dict[str, Array]:
    """Each state's rate from the numeric Cartesian reference at the sample points."""
    s = sample
    psi = s["phi0"] + s["theta_e"]
    p = model.parameters
    if model.name == "kinematic_bicycle":
        velocity = reference.kinematic_velocity(psi, s["v"], s["delta"], p["L"])
        body = {"v": s["a"].copy()}
    else:
        velocity = reference.dynamic_velocity(psi, s["v_x"], s["v_y"], s["r"])
        body = reference.dynamic_body_rates(s["v_x"], s["v_y"], s["r"], s["a"], s["delta"], p)
    d_rate, theta_rate = reference.frenet_rates(
        s["d_e"], s["theta_e"], s["kappa"], s["phi0"], velocity
    )
    return {"d_e": d_rate, "theta_e": theta_rate, **body}


def _where(model: ModelSpec, sample: Mapping[str, Array], i: int) -> str:
    return ", ".join(f"{n}={sample[n][i]:.6g}" for n in model.input_names)


def _numeric_items(
    model: ModelSpec, given: Mapping[str, sympy.Expr], sample: Mapping[str, Array]
) -> list[CrossCheckItem]:
    states = [s for s in model.states if s in given]
    if not states:
        return []
    try:
        values = _program(model, [given[s] for s in states]).evaluate_point(_inputs(model, sample))
    except ExpressionError as exc:
        return [CrossCheckItem(f"numeric: {s}", False, exc.one_line()) for s in states]
    ref = reference_rates(model, sample)
    n = sample["kappa"].size
    box = ", ".join(
        f"{k} in [{float(v.min()):.4g}, {float(v.max()):.4g}]" for k, v in sample.items()
    )
    items = []
    for state, value in zip(states, values, strict=True):
        items.append(_compare(model, sample, state, value, ref[state], n, box))
    return items


def _compare(
    model: ModelSpec,
    sample: Mapping[str, Array],
    state: str,
    value: Array,
    ref: Array,
    n: int,
    box: str,
) -> CrossCheckItem:
    name = f"numeric: {state}"
    bad = ~np.isfinite(value)
    if bad.any():
        i = int(np.argmax(bad))
        return CrossCheckItem(
            name, False, f"the given equation is not finite at {_where(model, sample, i)}"
        )
    err = np.abs(value - ref)
    scale = float(np.abs(ref).max()) or 1.0
    rel = err / (np.abs(ref) + scale)
    i = int(np.argmax(rel))
    worst_abs, worst_rel = float(err.max()), float(rel[i])
    if worst_rel <= NUMERIC_TOLERANCE:
        detail = (
            f"{n} points ({n - int(np.count_nonzero(sample['kappa']))} on a straight path; "
            f"{box}): max normalised error {worst_rel:.2e} <= {NUMERIC_TOLERANCE:.0e}"
        )
        return CrossCheckItem(name, True, detail, worst_abs, worst_rel)
    detail = (
        f"given {float(value[i]):.9g} but geometry gives {float(ref[i]):.9g} at "
        f"{_where(model, sample, i)} (normalised error {worst_rel:.2e} > "
        f"{NUMERIC_TOLERANCE:.0e})"
    )
    return CrossCheckItem(name, False, detail, worst_abs, worst_rel)


# ---------------------------------------------------------------------------- symbolic
def is_zero(expr: sympy.Expr) -> bool:
    """True if sympy proves ``expr`` identically 0 (cheap rewrites first, then simplify)."""
    e = cast(sympy.Expr, sympy.cancel(sympy.together(expr)))
    if e == 0:
        return True
    e = cast(sympy.Expr, sympy.cancel(sympy.trigsimp(e)))
    if e == 0:
        return True
    return bool(sympy.simplify(e) == 0)


def _symbolic_items(
    model: ModelSpec, given: Mapping[str, sympy.Expr], numeric_ok: set[str]
) -> list[CrossCheckItem]:
    values = {symbol(k): exact(v) for k, v in model.parameters.items()}
    derivation = derive_frenet(model.name)
    kappa = symbol("kappa")
    R = derivation.radius
    checks: list[tuple[str, str, sympy.Expr, sympy.Expr]] = []
    for state in FRENET_STATES:
        if state not in given:
            continue
        g = given[state]
        checks += [
            ("symbolic straight path", state, g.xreplace({kappa: 0}), derivation.straight[state]),
            (
                "symbolic circle (kappa = 1/R)",
                state,
                g.xreplace({kappa: 1 / R}),
                derivation.circle_radius[state],
            ),
            ("symbolic circle (kappa)", state, g, derivation.circle_curvature[state]),
        ]
    for state, textbook in body_rates(model.name).items():
        if state in given:
            checks.append(("symbolic body frame", state, given[state], textbook))
    items = []
    for check, state, lhs, rhs in checks:
        name = f"{check}: {state}"
        if state not in numeric_ok:
            items.append(
                CrossCheckItem(
                    name, False, "not attempted: the numeric check shows the equation differs"
                )
            )
            continue
        derived = cast(sympy.Expr, rhs.xreplace(values))
        if is_zero(lhs - derived):
            items.append(CrossCheckItem(name, True, "given - derived simplifies to 0"))
        else:
            text = " ".join(str(derived).split())
            text = text if len(text) <= 300 else text[:297] + "..."
            detail = f"given - derived does not simplify to 0 (derived: {text})"
            items.append(CrossCheckItem(name, False, detail))
    return items


# ---------------------------------------------------------------------------- Jacobian
def _jacobian_items(
    model: ModelSpec, given: Mapping[str, sympy.Expr], sample: Mapping[str, Array], step: float
) -> list[CrossCheckItem]:
    states = [s for s in model.states if s in given]
    items = []
    for state in states:
        try:
            items.append(_jacobian_row(model, state, given[state], sample, step))
        except ExpressionError as exc:
            items.append(CrossCheckItem(f"jacobian: {state}", False, exc.one_line()))
    return items


def _jacobian_row(
    model: ModelSpec, state: str, f: sympy.Expr, sample: Mapping[str, Array], step: float
) -> CrossCheckItem:
    """Forward differences of ``f`` along every state against its symbolic derivatives."""
    name = f"jacobian: {state}"
    xs = [symbol(s) for s in model.states]
    first = [cast(sympy.Expr, sympy.diff(f, x)) for x in xs]
    second = [cast(sympy.Expr, sympy.diff(g, x)) for g, x in zip(first, xs, strict=True)]
    program = _program(model, [f, *first, *second])
    n = len(xs)
    base = program.evaluate_point(_inputs(model, sample))
    f0, jac, hess0 = base[0], base[1 : n + 1], base[n + 1 :]
    worst_ratio, worst_err, worst_col = 0.0, 0.0, model.states[0]
    parts = []
    for j, col in enumerate(model.states):
        shifted = dict(sample)
        shifted[col] = sample[col] + step
        moved = program.evaluate_point(_inputs(model, shifted))
        f1, hess1 = moved[0], moved[n + 1 + j]
        fd = (f1 - f0) / step
        err = np.abs(fd - jac[j])
        arrays = (fd, jac[j], hess0[j], hess1)
        if not all(np.isfinite(a).all() for a in arrays):
            return CrossCheckItem(name, False, f"non-finite derivative along {col}")
        curvature = float(np.maximum(np.abs(hess0[j]), np.abs(hess1)).max())
        size = float(np.maximum(np.abs(f0), np.abs(f1)).max())
        reach = float(np.abs(shifted[col]).max())
        slope = float(np.abs(jac[j]).max())
        bound = (
            TAYLOR_FACTOR * step / 2 * curvature
            + ROUNDING_FACTOR * _EPS * (size + reach * slope) / step
        )
        e = float(err.max())
        ratio = e / bound if bound > 0 else (0.0 if e == 0 else math.inf)
        parts.append(f"{col} {e:.2e}/{bound:.2e}")
        if ratio >= worst_ratio:
            worst_ratio, worst_err, worst_col = ratio, e, col
    summary = "; ".join(parts)
    if worst_ratio <= 1.0:
        detail = f"step {step:g}: max |FD - J| / bound per state: {summary}"
        return CrossCheckItem(name, True, detail, worst_err, None)
    detail = (
        f"forward difference along {worst_col} exceeds the second-order bound "
        f"({worst_ratio:.3g} x); step {step:g}: {summary}"
    )
    return CrossCheckItem(name, False, detail, worst_err, None)
