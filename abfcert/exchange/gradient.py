"""The barrier and its gradient as ONNX operators: a forward and a backward pass.

With ``n = (x − offset)/scale``, ``z_l = W_l h_{l−1} + b_l``, ``h_l = σ_l(z_l)``, ``B = h_L``:

    δ_L = σ_L′(z_L)                      (∂B/∂z_L, one row per sample)
    δ_l = σ_l′(z_l) ⊙ (δ_{l+1} W_{l+1})  (∂B/∂z_l)
    ∂B/∂n = δ_1 W_1,   ∂B/∂x_i = (∂B/∂n)_i / scale_i

Identity layers contribute σ′ = 1 (no node). Every product stays a graph operation, even
between constants (a linear tail ``1·W_L``): folding it in numpy would round, and the graph is
meant to be the candidate's function exactly.
"""

from __future__ import annotations

import numpy as np

from abfcert.exchange.builder import GraphBuilder
from abfcert.exchange.networks import dense, derivative, normalise
from abfcert.schema.candidate import Barrier


def value_and_gradient(b: GraphBuilder, x: str, barrier: Barrier) -> tuple[str, str]:
    """``B(x)`` (``[batch, 1]``) and ``∇B(x)`` in physical coordinates (``[batch, d]``, or
    ``[1, d]`` for a linear barrier, which broadcasts) from the domain coordinates ``x``."""
    n = normalise(b, x, barrier.inputs)
    zs, hs = dense(b, n, barrier.layers)
    delta = b.const([[1.0]], "one")  # ∂B/∂h_L
    for layer, z, h in reversed(list(zip(barrier.layers, zs, hs, strict=True))):
        d = derivative(b, z, h, layer.activation)
        if d is not None:
            delta = b.op("Mul", d, delta)
        # δ W: [batch, out] × [out, in]
        delta = b.op("Gemm", delta, b.const(np.array(layer.weights, dtype=np.float64), "W"))
    scale = np.array([[m.scale for m in barrier.inputs]])
    return hs[-1], b.op("Div", delta, b.const(scale, "scale"))
