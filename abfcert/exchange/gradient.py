"""The barrier and its gradient as ONNX operators: a forward and a backward pass.

With ``n = (x − offset)/scale``, ``z_l = W_l h_{l−1} + b_l``, ``h_l = σ_l(z_l)``, ``B = h_L``:

    δ_L = σ_L′(z_L)                      (∂B/∂z_L, one row per sample)
    δ_l = σ_l′(z_l) ⊙ (δ_{l+1} W_{l+1})  (∂B/∂z_l)
    ∂B/∂n = δ_1 W_1,   ∂B/∂x_i = (∂B/∂n)_i / scale_i

Identity layers contribute σ′ = 1; while every factor so far is constant (a linear tail) the
product is formed in numpy and only becomes a graph value when a data-dependent σ′ joins, so
a purely linear barrier has a constant gradient.
"""

from __future__ import annotations

import numpy as np

from abfcert.exchange.builder import GraphBuilder
from abfcert.exchange.networks import dense, derivative, normalise
from abfcert.schema.candidate import Barrier


def value_and_gradient(b: GraphBuilder, x: str, barrier: Barrier) -> tuple[str, str]:
    """``B(x)`` (``[batch, 1]``) and ``∇B(x)`` in physical coordinates (``[batch, d]``, or a
    ``[1, d]`` constant for a linear barrier) from the domain coordinates ``x``."""
    n = normalise(b, x, barrier.inputs)
    zs, hs = dense(b, n, barrier.layers)
    delta: str | np.ndarray = np.ones((1, 1))  # ∂B/∂h_L
    for layer, z, h in reversed(list(zip(barrier.layers, zs, hs, strict=True))):
        d = derivative(b, z, h, layer.activation)
        if d is not None:
            delta = b.op("Mul", d, b.const(delta) if isinstance(delta, np.ndarray) else delta)
        w = np.array(layer.weights, dtype=np.float64)
        # δ W: [batch, out] × [out, in] (in numpy while δ is still a constant)
        delta = delta @ w if isinstance(delta, np.ndarray) else b.op("Gemm", delta, b.const(w, "W"))
    scale = np.array([[m.scale for m in barrier.inputs]])
    if isinstance(delta, np.ndarray):
        return hs[-1], b.const(delta / scale, "grad")
    return hs[-1], b.op("Div", delta, b.const(scale, "scale"))
