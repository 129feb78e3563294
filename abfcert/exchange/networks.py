"""The candidate's networks as ONNX operators: normalisation, dense layers, σ and σ′.

These mirror the checker's float evaluation (:func:`abfcert.interval.mlp.forward_point`,
:class:`abfcert.check.problem.InputNormaliser`): ``n = (x − offset)/scale``,
``z_l = W_l h_{l−1} + b_l`` (Gemm with transB = 1, so W keeps the candidate's (out, in)
layout), ``h_l = σ_l(z_l)``. Derivatives, for the barrier's backward pass:

    tanh′ = 1 − h²     sigmoid′ = h(1 − h)     softplus′ = sigmoid(z)
    square′ = 2z       identity′ = 1
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from abfcert.exchange.builder import GraphBuilder
from abfcert.schema.candidate import InputMap, Layer

_UNARY = {
    "tanh": "Tanh",
    "sigmoid": "Sigmoid",
    "softplus": "Softplus",
    "relu": "Relu",
    "abs": "Abs",
}


def normalise(b: GraphBuilder, x: str, inputs: Sequence[InputMap]) -> str:
    """``(x − offset)/scale`` per column (the steps that are identities are left out)."""
    offset = np.array([m.offset for m in inputs])
    scale = np.array([m.scale for m in inputs])
    if (offset != 0).any():
        x = b.op("Sub", x, b.const(offset[None, :], "offset"))
    if (scale != 1).any():
        x = b.op("Div", x, b.const(scale[None, :], "scale"))
    return x


def activation(b: GraphBuilder, z: str, name: str, *, softplus_op: bool = False) -> str:
    """σ(z). Softplus is ``log(1 + e^z)`` unless ``softplus_op`` (onnxruntime has no float64
    Softplus kernel; files meant for other tools use the operator)."""
    if name == "identity":
        return z
    if name == "square":
        return b.op("Mul", z, z)
    if name == "softplus" and not softplus_op:
        return b.op("Log", b.op("Add", b.op("Exp", z), b.const([[1.0]], "one")))
    return b.op(_UNARY[name], z)


def derivative(b: GraphBuilder, z: str, h: str, name: str) -> str | None:
    """σ′(z) as a graph value (None for identity: σ′ = 1)."""
    if name == "identity":
        return None
    if name == "tanh":
        return b.op("Sub", b.const([[1.0]], "one"), b.op("Mul", h, h))
    if name == "sigmoid":
        return b.op("Mul", h, b.op("Sub", b.const([[1.0]], "one"), h))
    if name == "softplus":
        return b.op("Sigmoid", z)
    if name == "square":
        return b.op("Mul", z, b.const([[2.0]], "two"))
    raise ValueError(f"{name} has no derivative here (barriers are C¹)")


def dense(
    b: GraphBuilder, x: str, layers: Sequence[Layer], *, softplus_op: bool = False
) -> tuple[list[str], list[str]]:
    """Forward pass: the pre-activations ``z_l`` and outputs ``h_l`` of every layer."""
    zs, hs = [], []
    h = x
    for layer in layers:
        w = np.array(layer.weights, dtype=np.float64)
        bias = np.array(layer.bias, dtype=np.float64)
        z = b.op("Gemm", h, b.const(w, "W"), b.const(bias, "b"), transB=1)
        h = activation(b, z, layer.activation, softplus_op=softplus_op)
        zs.append(z)
        hs.append(h)
    return zs, hs
