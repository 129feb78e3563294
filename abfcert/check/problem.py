"""A candidate compiled once into the evaluators the checker needs.

Variables. Every per-cell computation works on a box over the *variable table*
``states + disturbances + signals`` (observed states from the cell, hidden states from H,
disturbances from W, signals from their declared intervals). The controller reads columns of
that table; f reads the states, the controls and the disturbances.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property

import numpy as np
import sympy

from abfcert.errors import IllDefinedModelError, InputError
from abfcert.interval import elementary as iv
from abfcert.interval.batching import map_fixed_batches
from abfcert.interval.compiler import Program
from abfcert.interval.core import Interval, div, sub
from abfcert.interval.crown import CrownModel, LinearBounds, output_linear_bounds
from abfcert.interval.crown import output_bounds as crown_output_bounds
from abfcert.interval.float32 import Float32Network, output_error, squash_error
from abfcert.interval.mlp import (
    Network,
    build_network,
    forward_point,
    value_and_jacobian_bounds,
    value_bounds,
)
from abfcert.interval.rounding import F64, down, up
from abfcert.interval.taylor import TaylorModel, value_and_gradient_bounds, value_bounds_mean_value
from abfcert.schema.candidate import (
    AnalyticController,
    Candidate,
    ExternalController,
    InputMap,
    Layer,
    MLPController,
)
from abfcert.systems.language import symbol
from abfcert.systems.parser import parse_expression

SEARCH_ROWS = 64
"""Rows per batch of the searches' float evaluations (small: searches evaluate few points)."""


def _network(layers: list[Layer]) -> Network:
    return build_network(
        [
            (
                np.array(l.weights, dtype=np.float64),
                np.array(l.bias, dtype=np.float64),
                l.activation,
            )
            for l in layers
        ]
    )


@dataclass(frozen=True)
class InputNormaliser:
    """``(x − offset)/scale`` per column, outward-rounded on boxes."""

    columns: tuple[int, ...]
    offset: F64
    scale: F64

    @staticmethod
    def build(inputs: list[InputMap], index: dict[str, int]) -> InputNormaliser:
        return InputNormaliser(
            tuple(index[m.source] for m in inputs),
            np.array([m.offset for m in inputs]),
            np.array([m.scale for m in inputs]),
        )

    def boxes(self, lo: F64, hi: F64) -> tuple[F64, F64]:
        cols = list(self.columns)
        x = Interval(lo[:, cols], hi[:, cols])
        y = div(sub(x, Interval.of(self.offset)), Interval.of(self.scale))
        return y.lo, y.hi

    def points(self, x: F64) -> F64:
        return (x[:, list(self.columns)] - self.offset) / self.scale


@dataclass(frozen=True)
class MLPPolicy:
    """A neural controller: normalise → network → squash/scale → saturate."""

    normaliser: InputNormaliser
    net: Network
    crown: CrownModel | None
    squash: str
    low: F64 | None
    high: F64 | None
    order: tuple[int, ...]  # network output j drives control order[j]
    float32: Float32Network | None = None  # executes in binary32: its rounding is enclosed

    def float32_error(self, var_lo: F64, var_hi: F64) -> F64 | None:
        """The a priori float32 error of the network's outputs over the variable boxes (None
        for a float64 controller); it bounds the error over every sub-box too."""
        if self.float32 is None:
            return None
        lo, hi = self.normaliser.boxes(var_lo, var_hi)
        return output_error(self.float32, lo, hi)

    def bounds(
        self, var_lo: F64, var_hi: F64, *, tight: bool = True, float32_error: F64 | None = None
    ) -> tuple[F64, F64]:
        """The controls over the variable boxes: the exact network's output bounds, widened
        by the a priori float32 evaluation error when the controller runs in float32
        (``float32_error``: one already bounded over boxes containing these)."""
        lo, hi = self.normaliser.boxes(var_lo, var_hi)
        if tight and self.crown is not None:
            y_lo, y_hi = crown_output_bounds(self.crown, lo, hi)
        else:
            y_lo, y_hi = value_bounds(self.net, lo, hi)
        return self._controls(y_lo, y_hi, float32_error, lo, hi)

    @property
    def linear(self) -> bool:
        """Whether CROWN's linear bounds of the network (:meth:`bounds_and_linear`) exist: an
        exact network, its output layer affine."""
        return (
            self.crown is not None
            and self.float32 is None
            and self.net.layers[-1].activation.name == "identity"
        )

    def bounds_and_linear(self, var_lo: F64, var_hi: F64) -> tuple[F64, F64, LinearBounds]:
        """:meth:`bounds` (tight) and the CROWN linear bounds of the network's output over the
        normalised boxes, from one CROWN pass (the bounds are the very same floats)."""
        assert self.crown is not None and self.linear
        lo, hi = self.normaliser.boxes(var_lo, var_hi)
        lb = output_linear_bounds(self.crown, lo, hi)
        u_lo, u_hi = self._controls(lb.z_lo, lb.z_hi, None, lo, hi)
        return u_lo, u_hi, lb

    def _controls(
        self, y_lo: F64, y_hi: F64, float32_error: F64 | None, lo: F64, hi: F64
    ) -> tuple[F64, F64]:
        """The network's output bounds to control bounds: float32 error, squash, order."""
        e_y = None
        if self.float32 is not None:
            e_y = output_error(self.float32, lo, hi) if float32_error is None else float32_error
            y_lo, y_hi = down(y_lo - e_y), up(y_hi + e_y)
        y = Interval(y_lo, y_hi)
        if self.squash == "tanh":
            assert self.low is not None and self.high is not None
            t = iv.tanh(y)
            half = Interval.of(0.5 * (self.high - self.low))  # exact: low, high floats
            half = Interval(np.nextafter(half.lo, -np.inf), np.nextafter(half.hi, np.inf))
            y = Interval.of(self.low) + (t + 1.0) * half
            if e_y is not None:  # the squash's own float32 operations (ỹ's error is in y)
                e_u = squash_error(np.zeros_like(e_y), self.low, self.high)
                y = Interval(down(y.lo - e_u), up(y.hi + e_u))
        return _reorder(y, self.order)

    def points(self, var: F64) -> F64:
        """Plain float controls at points (searches only), on fixed row batches."""
        y = _rows(lambda v: forward_point(self.net, self.normaliser.points(v)), var)
        if self.squash == "tanh":
            assert self.low is not None and self.high is not None
            y = self.low + (np.tanh(y) + 1.0) * (0.5 * (self.high - self.low))
        out = np.empty_like(y)
        out[:, list(self.order)] = y
        return out


def _rows(fn: Callable[[F64], F64], x: F64) -> F64:
    """``fn`` on fixed row batches: BLAS may round a row by how many rows a product has, and a
    search's float points must not depend on the cells searched with it."""
    if x.shape[0] == 0:
        return fn(x)
    return map_fixed_batches(lambda a: (fn(a),), [x], rows=SEARCH_ROWS)[0]


def _reorder(y: Interval, order: tuple[int, ...]) -> tuple[F64, F64]:
    lo = np.empty_like(y.lo)
    hi = np.empty_like(y.hi)
    lo[:, list(order)] = y.lo
    hi[:, list(order)] = y.hi
    return lo, hi


@dataclass(frozen=True)
class AnalyticPolicy:
    """A control law given as expressions over the variable table."""

    program: Program

    def bounds(self, var_lo: F64, var_hi: F64, *, tight: bool = True) -> tuple[F64, F64]:
        outs = self.program.evaluate(
            [Interval(var_lo[:, i], var_hi[:, i]) for i in range(var_lo.shape[1])]
        )
        return np.stack([o.lo for o in outs], axis=1), np.stack([o.hi for o in outs], axis=1)

    def points(self, var: F64) -> F64:
        outs = self.program.evaluate_point([var[:, i] for i in range(var.shape[1])])
        return np.stack(outs, axis=1)


@dataclass(frozen=True)
class BarrierModel:
    """The barrier with its normalisation; gradients are returned in physical coordinates."""

    normaliser: InputNormaliser
    net: Network
    taylor: TaylorModel | None

    def value_bounds(self, lo: F64, hi: F64, *, method: str = "ibp") -> tuple[F64, F64]:
        """B over boxes by ``ibp``, the ``mean_value`` form with an IBP gradient, or the
        ``taylor`` mean-value form (each sound; callers intersect them)."""
        n_lo, n_hi = self.normaliser.boxes(lo, hi)
        if method == "ibp" or self.taylor is None:
            v_lo, v_hi = value_bounds(self.net, n_lo, n_hi)
            return v_lo[:, 0], v_hi[:, 0]
        if method == "mean_value":
            return value_bounds_mean_value(self.taylor, n_lo, n_hi)
        t_lo, t_hi, _, _ = value_and_gradient_bounds(self.taylor, n_lo, n_hi)
        return t_lo, t_hi

    def value_and_gradient_bounds(
        self, lo: F64, hi: F64, *, tight: bool = True
    ) -> tuple[F64, F64, F64, F64]:
        n_lo, n_hi = self.normaliser.boxes(lo, hi)
        v_lo, v_hi, g_lo, g_hi = value_and_jacobian_bounds(self.net, n_lo, n_hi)
        v_lo, v_hi = v_lo[:, 0], v_hi[:, 0]
        g_lo, g_hi = g_lo[:, 0, :], g_hi[:, 0, :]
        if tight and self.taylor is not None:
            t_lo, t_hi, tg_lo, tg_hi = value_and_gradient_bounds(self.taylor, n_lo, n_hi)
            v_lo, v_hi = np.maximum(v_lo, t_lo), np.minimum(v_hi, t_hi)
            g_lo, g_hi = np.maximum(g_lo, tg_lo), np.minimum(g_hi, tg_hi)
        # chain rule: ∂B/∂x_i = ∂N/∂n_i / scale_i
        g = div(Interval(g_lo, g_hi), Interval.of(self.normaliser.scale))
        return v_lo, v_hi, g.lo, g.hi

    def points(self, x: F64) -> F64:
        """Plain float B at points (searches only), on fixed row batches."""
        return _rows(lambda v: forward_point(self.net, self.normaliser.points(v))[:, 0], x)

    def gradient_points(self, x: F64) -> F64:
        """Plain float ∇B at points (searches only), on fixed row batches."""
        from abfcert.interval.mlp import gradient_point

        def grad(v: F64) -> F64:
            g = gradient_point(self.net, self.normaliser.points(v))[:, 0, :]
            return g / self.normaliser.scale

        return _rows(grad, x)


def _params(values: dict[str, float]) -> dict[sympy.Symbol, sympy.Rational]:
    """Parameters mean their binary64 values exactly."""
    return {symbol(k): sympy.Rational(Fraction(v)) for k, v in values.items()}


@dataclass(frozen=True)
class ExternalPolicy:
    """A controller the checker cannot see: any attempt to evaluate or bound it is refused
    (only the sampled mode, which reads the driver's transitions, accepts it)."""

    name: str

    def _refuse(self) -> InputError:
        return InputError(
            f"the controller {self.name!r} is external: abfcert cannot evaluate or bound it "
            "(only the sampled mode, from a driver's transitions, can check this candidate)",
            field="candidate.controller",
        )

    def bounds(self, var_lo: F64, var_hi: F64, *, tight: bool = True) -> tuple[F64, F64]:
        raise self._refuse()

    def points(self, var: F64) -> F64:
        raise self._refuse()


@dataclass(frozen=True)
class Problem:
    """Everything a worker needs to check cells, built once from the candidate."""

    candidate: Candidate
    states: tuple[str, ...]
    dims: tuple[str, ...]  # domain (barrier) dimensions, in order
    hidden: tuple[str, ...]
    variables: tuple[str, ...]  # states + disturbances + signals
    var_lo: F64  # default box of every variable (domain/hidden/W/signal intervals)
    var_hi: F64
    dim_columns: tuple[int, ...]  # column of each domain dim in the variable table
    hidden_columns: tuple[int, ...]
    disturbance_columns: tuple[int, ...]
    control_lo: F64
    control_hi: F64
    f: Program  # inputs: states + controls + disturbances
    f_dims: tuple[int, ...]  # output index of f for each domain dim
    f_hidden: tuple[int, ...]
    policy: MLPPolicy | AnalyticPolicy | ExternalPolicy
    barrier: BarrierModel
    domain_lo: F64
    domain_hi: F64
    hold_dt: float | None = None  # zero-order-hold loop: the control period
    gamma: float | None = None  # the γ form of the condition: L_f B + γ B > τ on {B ≥ 0}

    @property
    def n_dims(self) -> int:
        return len(self.dims)

    @cached_property
    def control_derivatives(self) -> Program | None:
        """``∂f_i/∂u_j`` (output ``j·n_states + i``) when f is smooth in the controls, else
        None (:func:`_control_derivatives`); built on first use, as only the monotone
        substitution needs it and differentiating a long model takes seconds."""
        return _control_derivatives(self.f, len(self.states), len(self.control_lo))


def _variable_box(c: Candidate, index: dict[str, int]) -> tuple[F64, F64]:
    """The default box of every variable: domain, hidden box, disturbance and signal
    intervals."""
    var_lo = np.empty(len(index))
    var_hi = np.empty(len(index))
    boxes = [(c.domain.dims, c.domain.lo, c.domain.hi)]
    if c.hidden is not None:
        boxes.append((c.hidden.dims, c.hidden.lo, c.hidden.hi))
    boxes.append(
        (
            [w.name for w in [*c.system.disturbances, *c.signals]],
            [w.lo for w in [*c.system.disturbances, *c.signals]],
            [w.hi for w in [*c.system.disturbances, *c.signals]],
        )
    )
    for dims, lo, hi in boxes:
        for d, a, b in zip(dims, lo, hi, strict=True):
            var_lo[index[d]], var_hi[index[d]] = a, b
    return var_lo, var_hi


def _substitute(
    expr: sympy.Expr, values: dict[str, float], *, where: str, field: str
) -> sympy.Expr:
    """``expr`` with the parameters' exact values; a value that makes it undefined (a division
    by zero, say) is refused naming the parameter."""
    out = expr.subs(_params(values))
    if not out.has(sympy.zoo, sympy.nan, sympy.oo, -sympy.oo):
        return out
    for name, v in values.items():
        alone = expr.subs(symbol(name), sympy.Rational(Fraction(v)))
        if alone.has(sympy.zoo, sympy.nan, sympy.oo, -sympy.oo):
            raise IllDefinedModelError(
                f"{name} = {v!r} makes {where} undefined (a division by zero or a pole)",
                field=f"{field}.{name}",
            )
    raise IllDefinedModelError(
        f"the parameters together make {where} undefined (a division by zero or a pole)",
        field=field,
    )


def _plant(c: Candidate) -> Program:
    """f over (states, controls, disturbances), the parameters substituted exactly."""
    sysm = c.system
    states = list(sysm.states)
    inputs = [*states, *(u.name for u in sysm.controls), *(w.name for w in sysm.disturbances)]
    exprs = [
        _substitute(
            parse_expression(
                sysm.equations[s], [*inputs, *sysm.parameters], field=f"system.equations.{s}"
            ),
            sysm.parameters,
            where=f"system.equations.{s}",
            field="system.parameters",
        )
        for s in states
    ]
    return Program(
        exprs, [symbol(n) for n in inputs], contexts=[f"system.equations.{s}" for s in states]
    )


def _policy(
    c: Candidate, variables: tuple[str, ...]
) -> MLPPolicy | AnalyticPolicy | ExternalPolicy:
    index = {v: i for i, v in enumerate(variables)}
    controls = [u.name for u in c.system.controls]
    ctrl = c.controller
    if isinstance(ctrl, ExternalController):
        return ExternalPolicy(ctrl.name)
    if isinstance(ctrl, MLPController):
        net = _network(ctrl.layers)
        try:
            crown = CrownModel.build(net)
        except ValueError:
            crown = None
        return MLPPolicy(
            InputNormaliser.build(ctrl.inputs, index),
            net,
            crown,
            ctrl.output.squash,
            None if ctrl.output.low is None else np.array(ctrl.output.low),
            None if ctrl.output.high is None else np.array(ctrl.output.high),
            tuple(controls.index(u) for u in ctrl.controls),
            Float32Network.build(net) if ctrl.precision == "float32" else None,
        )
    assert isinstance(ctrl, AnalyticController)
    names_g = [*variables, *ctrl.parameters]
    laws = [
        _substitute(
            parse_expression(ctrl.laws[u], names_g, field=f"controller.laws.{u}"),
            ctrl.parameters,
            where=f"controller.laws.{u}",
            field="controller.parameters",
        )
        for u in controls
    ]
    return AnalyticPolicy(
        Program(
            laws,
            [symbol(v) for v in variables],
            contexts=[f"controller.laws.{u}" for u in controls],
        )
    )


def _float32_safe(policy: MLPPolicy, var_lo: F64, var_hi: F64) -> None:
    """A float32 controller must not overflow binary32 anywhere in the domain × H × W × signals
    (a NaN or infinite action is not a control the certificate could cover)."""
    if policy.float32 is None:
        return
    lo, hi = policy.normaliser.boxes(var_lo[None, :], var_hi[None, :])
    if not np.isfinite(output_error(policy.float32, lo, hi)).all():
        raise InputError(
            "the float32 controller may overflow binary32 over the domain (inputs or "
            "pre-activations near 2^126); it cannot be certified as executed",
            field="controller.precision",
        )


def _barrier(c: Candidate) -> BarrierModel:
    bnet = _network(c.barrier.layers)
    try:
        taylor = TaylorModel.build(bnet)
    except ValueError:
        taylor = None
    dims = {d: i for i, d in enumerate(c.domain.dims)}
    return BarrierModel(InputNormaliser.build(c.barrier.inputs, dims), bnet, taylor)


SMOOTH_OPS = frozenset(
    {"sym", "const", "add", "mul", "div", "pow", "sin", "cos", "tan", "atan", "exp", "tanh"}
)
"""Operations whose interval evaluation encloses a function smooth wherever the enclosure is
finite (a pole, a division by an interval holding 0, gives an unbounded one); ``sqrt``,
``log`` and the kinks of ``abs``, ``min``, ``max`` and ``atan2`` are left out."""


def _control_derivatives(f: Program, n_states: int, n_controls: int) -> Program | None:
    """``∂f_i/∂u_j`` for every state i and control j (output ``j·n_states + i``), when f and
    its derivatives use only :data:`SMOOTH_OPS`, so that on a box where an enclosure of
    ``∂f/∂u_j`` is finite, f is continuously differentiable in u_j; None otherwise."""
    controls = f.inputs[n_states : n_states + n_controls]
    try:
        d = Program([sympy.diff(e, u) for u in controls for e in f.exprs], f.inputs)
    except (InputError, TypeError, ValueError, KeyError):  # a derivative it cannot compile
        return None
    ops = {op for op, _, _ in (*f.nodes, *d.nodes)}
    return d if ops <= SMOOTH_OPS else None


def compile_candidate(c: Candidate) -> Problem:
    """Compile a structurally valid candidate; expression errors name their field."""
    sysm = c.system
    states = tuple(sysm.states)
    disturbances = [w.name for w in sysm.disturbances]
    variables = (*states, *disturbances, *(s.name for s in c.signals))
    index = {v: i for i, v in enumerate(variables)}
    dims = tuple(c.domain.dims)
    hidden = tuple(c.hidden_states)
    f = _plant(c)
    var_lo, var_hi = _variable_box(c, index)
    policy = _policy(c, variables)
    if isinstance(policy, MLPPolicy):
        _float32_safe(policy, var_lo, var_hi)
    barrier = _barrier(c)
    if len(c.grid.cells) != len(dims):  # pragma: no cover - schema checks it
        raise InputError("grid.cells needs one entry per domain dimension", field="grid.cells")
    return Problem(
        candidate=c,
        states=states,
        dims=dims,
        hidden=hidden,
        variables=variables,
        var_lo=var_lo,
        var_hi=var_hi,
        dim_columns=tuple(index[d] for d in dims),
        hidden_columns=tuple(index[h] for h in hidden),
        disturbance_columns=tuple(index[w] for w in disturbances),
        control_lo=np.array([u.lo for u in sysm.controls]),
        control_hi=np.array([u.hi for u in sysm.controls]),
        f=f,
        f_dims=tuple(states.index(d) for d in dims),
        f_hidden=tuple(states.index(h) for h in hidden),
        policy=policy,
        barrier=barrier,
        domain_lo=np.array(c.domain.lo),
        domain_hi=np.array(c.domain.hi),
        hold_dt=c.loop.dt if c.loop.kind == "zero_order_hold" else None,
        gamma=c.condition.gamma if c.condition.kind == "gamma" else None,
    )
