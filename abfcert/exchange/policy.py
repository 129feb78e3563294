"""The controller as ONNX operators, exactly as the checker's float evaluation acts.

MLP: gather its inputs, ``(x − offset)/scale``, the layers, the squash
``u = low + (tanh(y) + 1)·half`` with ``half = 0.5 (high − low)`` (as
:meth:`abfcert.check.problem.MLPPolicy.points` computes it), reordered into the system's
control order. Analytic: its laws as expressions. Then saturation to the actuator box U, as
the environment clips, in one of two forms equal in real arithmetic:

* ``minmax``: ``Min(Max(u, lo), hi)`` (what the checker evaluates, bit for bit);
* ``relu``:   ``lo + Relu(u − lo) − Relu(u − hi)`` (piecewise linear through ReLUs, which
  CROWN-style verifiers relax far better than a Min/Max against constants).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from abfcert.check.problem import AnalyticPolicy, Problem
from abfcert.exchange.builder import GraphBuilder
from abfcert.exchange.expressions import ExpressionCompiler
from abfcert.exchange.networks import dense, normalise
from abfcert.schema.candidate import MLPController

Saturation = Literal["minmax", "relu"]


def controls(
    b: GraphBuilder,
    p: Problem,
    x: str,
    column: dict[str, int],
    exprs: ExpressionCompiler,
    saturation: Saturation,
) -> str:
    """The saturated controls ``[batch, m]`` in the system's order, from the graph input ``x``
    (``column`` maps every variable name to its column of ``x``)."""
    ctrl = p.candidate.controller
    if isinstance(ctrl, MLPController):
        idx = [column[m.source] for m in ctrl.inputs]
        h = normalise(b, b.op("Gather", x, b.ints(idx, "cols"), axis=1), ctrl.inputs)
        _, hs = dense(b, h, ctrl.layers)
        y = hs[-1]
        out = ctrl.output
        if out.squash == "tanh":
            assert out.low is not None and out.high is not None
            low, high = np.array(out.low), np.array(out.high)
            t1 = b.op("Add", b.op("Tanh", y), b.const([[1.0]], "one"))
            half = b.op(
                "Mul",
                b.op("Sub", b.const(high[None, :], "high"), b.const(low[None, :], "low")),
                b.const([[0.5]], "half"),
            )  # (high − low)/2, exact in reals
            y = b.op("Add", b.const(low[None, :], "low"), b.op("Mul", t1, half))
        names = [u.name for u in p.candidate.system.controls]
        order = [names.index(u) for u in ctrl.controls]  # network output j drives order[j]
        inverse = [order.index(i) for i in range(len(names))]
        if inverse != list(range(len(names))):
            y = b.op("Gather", y, b.ints(inverse, "order"), axis=1)
        u = y
    else:
        assert isinstance(p.policy, AnalyticPolicy)
        laws = [exprs.column(e) for e in p.policy.program.exprs]
        u = laws[0] if len(laws) == 1 else b.op("Concat", *laws, axis=1)
    return saturate(b, u, p.control_lo, p.control_hi, saturation)


def saturate(b: GraphBuilder, u: str, lo: np.ndarray, hi: np.ndarray, form: Saturation) -> str:
    lo_c, hi_c = b.const(lo[None, :], "u_lo"), b.const(hi[None, :], "u_hi")
    if form == "minmax":
        return b.op("Min", b.op("Max", u, lo_c), hi_c)
    above_lo = b.op("Relu", b.op("Sub", u, lo_c))
    above_hi = b.op("Relu", b.op("Sub", u, hi_c))
    return b.op("Sub", b.op("Add", lo_c, above_lo), above_hi)
