"""A chain of ONNX nodes read as the candidate's MLP, exactly.

The grammar (after dropping Identity and ``Flatten(axis=1)``)::

    chain  := prefix layer+ suffix [Clip]
    prefix := affine*                     input normalisation
    layer  := (Gemm | MatMul [Add]) [Relu | Tanh | Sigmoid | Softplus | Abs | square]
    suffix := affine*                     output scaling (the tanh squash, or a layer)
    affine := Add | Sub | Mul | Div | Neg by constants

``Gemm`` means ``z = A Bᵀ + C`` (transB = 1) or ``A B + C`` (transB = 0) with alpha = beta = 1,
``MatMul`` means ``z = A M`` (the weights are ``Mᵀ``). The prefix becomes the candidate's
input offsets/scales when that is exact (:mod:`abfcert.exchange.affine`), else an identity
layer in front; a final ``Tanh`` followed by affine scaling becomes the controller's tanh
squash when it is exactly ``low + (tanh(y) + 1)(high − low)/2``, else the tanh stays the last
layer's activation and the scaling becomes an identity layer. Anything else is refused with
one line naming the node.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from abfcert.errors import InputError
from abfcert.exchange.affine import (
    AFFINE_OPS,
    Affine,
    as_input_map,
    as_layer,
    as_squash,
    compose,
)
from abfcert.exchange.chain import Chain, Step
from abfcert.schema.common import Limits

ACTIVATIONS = {
    "Relu": "relu",
    "Tanh": "tanh",
    "Sigmoid": "sigmoid",
    "Softplus": "softplus",
    "Abs": "abs",
    "Square": "square",  # Mul(t, t) or Pow(t, 2), see chain
}
GRAMMAR = "[normalisation] (Gemm | MatMul[+Add]) [activation] ... [output scaling] [Clip]"
Role = Literal["barrier", "controller"]


@dataclass
class Network:
    """What an ONNX MLP contributes to a candidate."""

    layers: list[tuple[np.ndarray, np.ndarray, str]]  # (W (out, in), b, activation)
    normalisation: list[tuple[float, float]] | None = None  # (offset, scale) per input
    squash: tuple[list[float], list[float]] | None = None  # tanh squash (low, high)
    clip: tuple[float, float] | None = None  # a final Clip's (min, max)
    notes: list[str] = field(default_factory=list)

    @property
    def n_in(self) -> int:
        return int(self.layers[0][0].shape[1])

    @property
    def n_out(self) -> int:
        return int(self.layers[-1][0].shape[0])

    def layer_dicts(self) -> list[dict[str, Any]]:
        return [
            {"weights": w.tolist(), "bias": b.tolist(), "activation": act}
            for w, b, act in self.layers
        ]


def read_network(
    chain: Chain,
    what: str,
    *,
    role: Role,
    template_squash: tuple[list[float], list[float]] | Literal["none"] | None = None,
) -> Network:
    """Interpret ``chain``. ``template_squash``: the template's tanh bounds, ``"none"`` when
    the template says the controller has no squash, None when it says nothing."""
    steps = [s for s in chain.steps if not _is_noop(s)]
    i = 0
    prefix: list[Step] = []
    while i < len(steps) and steps[i].op in AFFINE_OPS:
        prefix.append(steps[i])
        i += 1
    layers: list[tuple[np.ndarray, np.ndarray, str]] = []
    while i < len(steps) and steps[i].op in ("Gemm", "MatMul"):
        w, b, i = _linear(steps, i, layers[-1][0].shape[0] if layers else None)
        act = "identity"
        if i < len(steps) and steps[i].op in ACTIVATIONS:
            act = ACTIVATIONS[steps[i].op]
            i += 1
        layers.append((w, b, act))
    if not layers:
        where = steps[i].label if i < len(steps) else what
        raise InputError(f"{where}: no Gemm or MatMul layer found; abfcert reads {GRAMMAR}")
    if len(layers) > Limits.MAX_LAYERS:
        raise InputError(f"{what} has {len(layers)} layers (limit {Limits.MAX_LAYERS})")
    suffix: list[Step] = []
    clip = None
    for k in range(i, len(steps)):
        s = steps[k]
        if s.op in AFFINE_OPS:
            suffix.append(s)
        elif s.op == "Clip" and k == len(steps) - 1 and role == "controller":
            clip = _clip(s)
        else:
            raise InputError(
                f"{s.label} is not supported at this position; abfcert reads {GRAMMAR}"
            )
    net = Network(layers, clip=clip)
    n_in = net.n_in
    if chain.input_width is not None and chain.input_width != n_in:
        raise InputError(
            f"{what}: the graph input has {chain.input_width} features but the first layer "
            f"reads {n_in} (wrong shapes)"
        )
    _normalisation(net, compose(prefix, n_in), what)
    _output(net, compose(suffix, net.n_out), what, role, template_squash)
    return net


def _is_noop(s: Step) -> bool:
    if s.op == "Identity":
        return True
    if s.op == "Flatten":
        if s.attrs.get("axis", 1) != 1:
            raise InputError(
                f"{s.label}: only Flatten(axis=1) (a no-op on [batch, features]) is read"
            )
        return True
    return False


def _linear(steps: list[Step], i: int, width: int | None) -> tuple[np.ndarray, np.ndarray, int]:
    """Weights (out, in), bias, and the index after the layer's linear part."""
    s = steps[i]
    if s.dynamic != 0:
        raise InputError(f"{s.label}: the network's value must be the first operand")
    m = s.const(1)
    if m is None or m.ndim != 2:
        raise InputError(f"{s.label}: the weights must be a constant matrix")
    if s.op == "Gemm":
        if s.attrs.get("transA", 0) != 0:
            raise InputError(f"{s.label}: transA is not supported")
        if s.attrs.get("alpha", 1.0) != 1.0 or s.attrs.get("beta", 1.0) != 1.0:
            raise InputError(f"{s.label}: Gemm with alpha or beta other than 1 is not supported")
        if set(s.attrs) - {"alpha", "beta", "transA", "transB"}:
            raise InputError(f"{s.label}: unknown Gemm attributes {sorted(s.attrs)}")
        w = m if s.attrs.get("transB", 0) == 1 else m.T
        c = s.const(2)
    else:
        w, c = m.T, None
    i += 1
    if c is not None:
        bias = _bias(c, w.shape[0], s)
    elif i < len(steps) and steps[i].op == "Add":
        # a bias-free product followed by Add(constant): the bias (W x + 0 + b = W x + b)
        other = [k for n, k in enumerate(steps[i].inputs) if n != steps[i].dynamic]
        if len(other) != 1 or other[0] is None:
            raise InputError(f"{steps[i].label} needs one constant operand")
        bias = _bias(other[0], w.shape[0], steps[i])
        i += 1
    else:
        bias = np.zeros(w.shape[0])
    if width is not None and w.shape[1] != width:
        raise InputError(
            f"{s.label} reads {w.shape[1]} features but the previous layer gives {width} "
            "(wrong shapes)"
        )
    if max(w.shape) > Limits.MAX_LAYER_WIDTH:
        raise InputError(f"{s.label}: a layer of shape {list(w.shape)} exceeds the width limit")
    return np.ascontiguousarray(w, dtype=np.float64), bias, i


def _bias(c: np.ndarray, out: int, s: Step) -> np.ndarray:
    if tuple(c.shape) in ((out,), (1, out)):
        return c.reshape(out).astype(np.float64)
    if c.size == 1:
        return np.full(out, float(c.reshape(-1)[0]))
    raise InputError(f"{s.label}: bias of shape {list(c.shape)} does not fit {out} outputs")


def _clip(s: Step) -> tuple[float, float]:
    lo, hi = s.const(1), s.const(2)
    if s.dynamic != 0 or (lo is not None and lo.size != 1) or (hi is not None and hi.size != 1):
        raise InputError(f"{s.label}: Clip needs constant scalar bounds")
    return (
        -np.inf if lo is None else float(lo.reshape(-1)[0]),
        np.inf if hi is None else float(hi.reshape(-1)[0]),
    )


def _diag_layer(w: list[float], b: list[float]) -> tuple[np.ndarray, np.ndarray, str]:
    return np.diag(np.array(w, dtype=np.float64)), np.array(b, dtype=np.float64), "identity"


def _normalisation(net: Network, m: Affine, what: str) -> None:
    if m.is_identity:
        return
    im = as_input_map(m)
    if im is not None:
        net.normalisation = im
        return
    layer = as_layer(m)
    if layer is None:
        raise InputError(
            f"{what}: the input normalisation is neither (x − offset)/scale nor w·x + b with "
            "float64 numbers exactly"
        )
    net.layers.insert(0, _diag_layer(*layer))
    net.notes.append("input normalisation kept as an identity layer (not exact as offset/scale)")


def _output(
    net: Network,
    m: Affine,
    what: str,
    role: Role,
    template: tuple[list[float], list[float]] | Literal["none"] | None,
) -> None:
    w, b, act = net.layers[-1]
    if role == "controller" and act == "tanh" and template != "none":
        sq = as_squash(m)
        if template is not None and sq != template:
            shown = f"onto low={sq[0]}, high={sq[1]}" if sq else "that is no exact squash"
            raise InputError(
                f"{what} ends in Tanh with output scaling {shown}, but the template's squash "
                f"is low={template[0]}, high={template[1]}: make them agree, or export the "
                "network without its squash"
            )
        if sq is not None:
            net.layers[-1] = (w, b, "identity")
            net.squash = sq
            return
    elif role == "controller" and isinstance(template, tuple):
        if not m.is_identity:
            raise InputError(
                f"{what}: the template squashes the output with tanh, so the ONNX must end at "
                "the pre-squash layer (no output scaling)"
            )
        net.squash = template
        return
    if m.is_identity:
        return
    layer = as_layer(m)
    if layer is None:
        raise InputError(f"{what}: the output scaling is not exact in float64")
    net.layers.append(_diag_layer(*layer))
