"""One ONNX graph computing ``(L_f B(x, w), B(x))`` for a candidate.

Input ``X`` of shape ``[batch, n]``: the domain dimensions, then the hidden states, the
disturbances and the observed signals (:func:`input_variables`). Output ``Y`` of shape
``[batch, 2]``:

    Y_0 = L_f B = Σ_i ∂B/∂x_i · f_i(x, h, sat(g(x, h, w, s)), w)      (boundary condition)
    Y_0 = L_f B + γ B                                                  (γ condition)
    Y_1 = B(x)

with ``f_i`` the model equations of the domain dimensions, ``g`` the controller (normalisation,
network, squash) and ``sat`` the saturation to the actuator box. This is the function the
checker bounds per cell and evaluates at points (:func:`abfcert.check.witness.lie_points`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from abfcert.check.problem import Problem
from abfcert.exchange.builder import Batch, GraphBuilder
from abfcert.exchange.expressions import ExpressionCompiler
from abfcert.exchange.gradient import value_and_gradient
from abfcert.exchange.policy import Saturation, controls
from abfcert.systems.language import symbol

INPUT, OUTPUT = "X", "Y"


@dataclass(frozen=True)
class Variable:
    name: str
    kind: str  # "state", "hidden state", "disturbance" or "signal"
    lo: float  # the variable's admissible interval (the domain's for states)
    hi: float


@dataclass(frozen=True)
class LieGraph:
    model: Any  # onnx.ModelProto
    variables: tuple[Variable, ...]  # X's columns in order
    rounded: tuple[str, ...] = ()  # constants that are not exact (π, huge rationals)

    def serialized(self) -> bytes:
        return bytes(self.model.SerializeToString())


def input_variables(p: Problem) -> tuple[Variable, ...]:
    """The graph's input columns: domain dims, hidden states, disturbances, signals."""
    c = p.candidate
    out = [
        Variable(d, "state", a, b)
        for d, a, b in zip(c.domain.dims, c.domain.lo, c.domain.hi, strict=True)
    ]
    if c.hidden is not None:
        box = dict(zip(c.hidden.dims, zip(c.hidden.lo, c.hidden.hi, strict=True), strict=True))
        out += [Variable(h, "hidden state", *box[h]) for h in p.hidden]
    out += [Variable(w.name, "disturbance", w.lo, w.hi) for w in c.system.disturbances]
    out += [Variable(s.name, "signal", s.lo, s.hi) for s in c.signals]
    return tuple(out)


def lie_graph(p: Problem, *, batch: Batch = 1, saturation: Saturation = "minmax") -> LieGraph:
    """The ``(L_f B, B)`` graph of the compiled candidate ``p``."""
    variables = input_variables(p)
    column = {v.name: i for i, v in enumerate(variables)}
    b = GraphBuilder("abfcert_lie")
    cols = {
        v.name: b.op("Gather", INPUT, b.ints([i], "col"), axis=1, stem=v.name)
        for i, v in enumerate(variables)
    }
    exprs = ExpressionCompiler(b, {symbol(n): s for n, s in cols.items()}, cols[variables[0].name])
    u = controls(b, p, INPUT, column, exprs, saturation)
    for j, c in enumerate(p.candidate.system.controls):
        exprs.symbols[symbol(c.name)] = b.op("Gather", u, b.ints([j], "col"), axis=1, stem=c.name)
    f = [exprs.column(p.f.exprs[k]) for k in p.f_dims]
    f_dims = f[0] if len(f) == 1 else b.op("Concat", *f, axis=1)
    dims = b.op("Gather", INPUT, b.ints(list(range(p.n_dims)), "dims"), axis=1)
    value, grad = value_and_gradient(b, dims, p.candidate.barrier)
    lie = b.op("ReduceSum", b.op("Mul", grad, f_dims), b.ints([1], "axis"), keepdims=1)
    if p.gamma is not None:
        lie = b.op("Add", lie, b.op("Mul", value, b.const([[p.gamma]], "gamma")))
    b.op("Concat", lie, value, axis=1, out=OUTPUT)
    doc = (
        "abfcert: Y_0 = L_f B"
        + (" + gamma*B" if p.gamma is not None else "")
        + ", Y_1 = B; X = "
        + ", ".join(v.name for v in variables)
    )
    model = b.model([(INPUT, [batch, len(variables)])], [(OUTPUT, [batch, 2])], doc)
    return LieGraph(model, variables, tuple(exprs.rounded))


def point_inputs(p: Problem, x: np.ndarray, fixed: np.ndarray) -> np.ndarray:
    """The graph input for :func:`abfcert.check.witness.lie_points`'s arguments (domain points
    ``x`` and full variable vectors ``fixed`` in the checker's variable order)."""
    index = {v: i for i, v in enumerate(p.variables)}
    full = fixed.copy()
    full[:, list(p.dim_columns)] = x
    return full[:, [index[v.name] for v in input_variables(p)]]
