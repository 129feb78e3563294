"""An ONNX graph as a *chain*: the one path of nodes from the graph input to its output.

An MLP is a chain: every node takes exactly one non-constant input (the value the previous
node produced) plus constants (initializers or ``Constant`` nodes). We walk forward from the
graph input, visiting each node at most once, so a cyclic or branching graph cannot loop the
walk: it is refused (value used twice, node with two non-constant inputs, node off the path,
value produced twice). Operators are checked against a whitelist here; what the chain *means*
is decided by :mod:`abfcert.exchange.mlp_import`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from abfcert.errors import InputError
from abfcert.exchange.model_file import node_label
from abfcert.exchange.tensors import to_float64

CHAIN_OPS = frozenset(
    {
        "Gemm",
        "MatMul",
        "Add",
        "Sub",
        "Mul",
        "Pow",
        "Div",
        "Neg",
        "Relu",
        "Tanh",
        "Sigmoid",
        "Softplus",
        "Abs",
        "Clip",
        "Identity",
        "Flatten",
    }
)
SUPPORTED = (
    "Gemm, MatMul(+Add), Relu, Tanh, Sigmoid, Softplus, Abs, squares (Mul(t, t), Pow(t, 2)), "
    "and Add/Sub/Mul/Div/Neg by constants for normalisation and output scaling "
    "(Identity, Flatten and a final Clip pass)"
)
_FLOAT_ELEMS = (1, 10, 11)  # float32, float16, float64


@dataclass(frozen=True)
class Step:
    """One node of the chain: its operator, its constant inputs, where the chain value enters."""

    op: str
    label: str  # for messages: "node 'name' (Op)"
    inputs: tuple[np.ndarray | None, ...]  # the constant at each input position; None elsewhere
    dynamic: int  # the input position of the chain value
    attrs: dict[str, Any] = field(default_factory=dict)

    def const(self, position: int) -> np.ndarray | None:
        return self.inputs[position] if position < len(self.inputs) else None


@dataclass(frozen=True)
class Chain:
    steps: tuple[Step, ...]
    input_width: int | None  # the declared last dimension of the graph input, if fixed


def build_chain(model: Any, what: str) -> Chain:
    """The chain of ``model``'s graph (refusing anything that is not one)."""
    g = model.graph
    consts = _constants(g, what)
    real_inputs = [v for v in g.input if v.name not in consts]
    if len(real_inputs) != 1:
        raise InputError(f"{what} must have exactly one graph input, has {len(real_inputs)}")
    if len(g.output) != 1:
        raise InputError(f"{what} must have exactly one graph output, has {len(g.output)}")
    width = _input_width(real_inputs[0], what)
    nodes = [(i, n) for i, n in enumerate(g.node) if n.op_type != "Constant"]
    consumers: dict[str, list[int]] = {}
    produced: set[str] = set(consts) | {real_inputs[0].name}
    for k, (i, n) in enumerate(nodes):
        if n.op_type not in CHAIN_OPS:
            raise InputError(
                f"{what}: {node_label(n, i)} is not supported; abfcert reads MLPs of {SUPPORTED}"
            )
        if len(n.output) != 1:
            raise InputError(f"{what}: {node_label(n, i)} must have exactly one output")
        if n.output[0] in produced:
            raise InputError(f"{what}: value {n.output[0]!r} is produced twice")
        produced.add(n.output[0])
        for name in dict.fromkeys(n.input):  # Mul(t, t) consumes t once
            if name and name not in consts:
                consumers.setdefault(name, []).append(k)
    steps: list[Step] = []
    value = real_inputs[0].name
    visited: set[int] = set()
    while value != g.output[0].name or consumers.get(value):
        users = consumers.get(value, [])
        if len(users) != 1:
            raise InputError(
                f"{what}: value {value!r} is used by {len(users)} nodes; an MLP is one chain "
                "from the input to the output"
            )
        k = users[0]
        if k in visited:  # pragma: no cover - a value is produced once, so a revisit needs a cycle
            raise InputError(f"{what} has a cycle")
        visited.add(k)
        i, n = nodes[k]
        steps.append(_step(n, i, value, consts, what))
        value = n.output[0]
    if len(visited) != len(nodes):
        k = min(set(range(len(nodes))) - visited)
        raise InputError(f"{what}: {node_label(nodes[k][1], nodes[k][0])} is not on the path")
    return Chain(tuple(steps), width)


def _constants(g: Any, what: str) -> dict[str, np.ndarray]:
    """Initializers and ``Constant`` outputs by name (float64, exact)."""
    out: dict[str, np.ndarray] = {}
    for t in g.initializer:
        if t.name in out:
            raise InputError(f"{what}: initializer {t.name!r} is defined twice")
        out[t.name] = to_float64(t, f"{what}: initializer {t.name!r}")
    for i, n in enumerate(g.node):
        if n.op_type != "Constant":
            continue
        label = f"{what}: {node_label(n, i)}"
        if len(n.output) != 1 or len(n.attribute) != 1 or n.input:
            raise InputError(f"{label} must have one value attribute and one output")
        a = n.attribute[0]
        if a.name == "value":
            value = to_float64(a.t, label)
        elif a.name == "value_float":
            value = np.array(float(a.f))
        elif a.name == "value_floats":
            value = np.array([float(x) for x in a.floats])
        else:
            raise InputError(f"{label}: attribute {a.name!r} is not read")
        if not np.isfinite(value).all():
            raise InputError(f"{label} holds NaN or infinite values")
        if n.output[0] in out:
            raise InputError(f"{what}: value {n.output[0]!r} is produced twice")
        out[n.output[0]] = value
    return out


def _input_width(v: Any, what: str) -> int | None:
    t = v.type.tensor_type if v.type.HasField("tensor_type") else None
    if t is None:
        raise InputError(f"{what}: the graph input {v.name!r} is not a tensor")
    if t.elem_type not in _FLOAT_ELEMS:
        raise InputError(f"{what}: the graph input {v.name!r} is not a float tensor")
    if not t.HasField("shape"):
        return None
    dims = list(t.shape.dim)
    if not 1 <= len(dims) <= 2:
        raise InputError(
            f"{what}: the graph input {v.name!r} has rank {len(dims)}; "
            "an MLP reads [batch, features] or [features]"
        )
    last = dims[-1]
    return int(last.dim_value) if last.HasField("dim_value") else None


def _step(n: Any, index: int, value: str, consts: dict[str, np.ndarray], what: str) -> Step:
    label = f"{what}: {node_label(n, index)}"
    if n.op_type == "Mul" and list(n.input) == [value, value]:
        return Step("Square", label, (None, None), 0)  # t·t: the square activation
    inputs: list[np.ndarray | None] = []
    dynamic = -1
    for pos, name in enumerate(n.input):
        if name == value:
            if dynamic >= 0:
                raise InputError(f"{label} reads the same value twice")
            dynamic = pos
            inputs.append(None)
        elif not name:
            inputs.append(None)  # an omitted optional input
        elif name in consts:
            inputs.append(consts[name])
        else:
            raise InputError(f"{label} has a second non-constant input {name!r}")
    step = Step(n.op_type, label, tuple(inputs), dynamic, _attributes(n, label))
    if n.op_type == "Pow":
        e = step.const(1)
        if dynamic != 0 or e is None or e.size != 1 or float(e.reshape(-1)[0]) != 2.0:
            raise InputError(f"{label}: only Pow(t, 2) (the square activation) is read")
        return Step("Square", label, (None, None), 0)
    return step


def _attributes(n: Any, label: str) -> dict[str, Any]:
    """Scalar and list attributes (float, int, floats, ints); anything else is refused."""
    out: dict[str, Any] = {}
    for a in n.attribute:
        t = int(a.type)
        if t == 1:
            out[a.name] = float(a.f)
        elif t == 2:
            out[a.name] = int(a.i)
        elif t == 6:
            out[a.name] = [float(x) for x in a.floats]
        elif t == 7:
            out[a.name] = [int(x) for x in a.ints]
        else:
            raise InputError(f"{label}: attribute {a.name!r} of type {t} is not read")
    return out
