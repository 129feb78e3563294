"""Hand-built ONNX graphs for the tests (onnx.helper), and running them in onnxruntime."""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

ELEM = {
    np.float32: TensorProto.FLOAT,
    np.float64: TensorProto.DOUBLE,
    np.float16: TensorProto.FLOAT16,
}


def chain_model(
    specs: list[tuple[Any, ...]],
    n_in: int,
    n_out: int,
    *,
    dtype: Any = np.float64,
    constant_nodes: bool = False,
    opset: int = 13,
) -> onnx.ModelProto:
    """A chain ``x → spec_0 → spec_1 → … → y``. A spec is ``(op, *constants, attrs?)``:
    constants (numpy arrays) become initializers (or Constant nodes), a trailing dict gives
    attributes; ``("Sub_from", c)`` is ``c − t``."""
    nodes, inits = [], []
    value = "x"
    for i, spec in enumerate(specs):
        op, *rest = spec
        attrs = rest.pop() if rest and isinstance(rest[-1], dict) else {}
        names = []
        for j, c in enumerate(rest):
            if c is None:
                names.append("")
                continue
            name = f"c{i}_{j}"
            t = numpy_helper.from_array(np.asarray(c, dtype=dtype), name)
            if constant_nodes:
                nodes.append(helper.make_node("Constant", [], [name], value=t))
            else:
                inits.append(t)
            names.append(name)
        out = "y" if i == len(specs) - 1 else f"v{i}"
        if op == "Sub_from":
            nodes.append(helper.make_node("Sub", [names[0], value], [out], name=f"n{i}"))
        else:
            nodes.append(helper.make_node(op, [value, *names], [out], name=f"n{i}", **attrs))
        value = out
    g = helper.make_graph(
        nodes,
        "test",
        [helper.make_tensor_value_info("x", ELEM[dtype], ["N", n_in])],
        [helper.make_tensor_value_info("y", ELEM[dtype], ["N", n_out])],
        initializer=inits,
    )
    m = helper.make_model(g, opset_imports=[helper.make_opsetid("", opset)])
    m.ir_version = 7
    return m


def as_float64(model: onnx.ModelProto) -> onnx.ModelProto:
    """The same graph with every float tensor widened to float64 (exact), for onnxruntime
    to evaluate a float32 file's real function in float64."""
    m = copy.deepcopy(model)

    def widen(t: onnx.TensorProto) -> onnx.TensorProto:
        if t.data_type in (TensorProto.FLOAT, TensorProto.FLOAT16):
            return numpy_helper.from_array(numpy_helper.to_array(t).astype(np.float64), t.name)
        return t

    for k, t in enumerate(list(m.graph.initializer)):
        m.graph.initializer[k].CopyFrom(widen(t))
    for n in m.graph.node:
        for a in n.attribute:
            if a.type == onnx.AttributeProto.TENSOR:
                a.t.CopyFrom(widen(a.t))
    for v in [*m.graph.input, *m.graph.output, *m.graph.value_info]:
        if v.type.tensor_type.elem_type in (TensorProto.FLOAT, TensorProto.FLOAT16):
            v.type.tensor_type.elem_type = TensorProto.DOUBLE
    return m


def run(model: onnx.ModelProto | bytes, x: np.ndarray) -> np.ndarray:
    """onnxruntime on float64 inputs (the graph's single input and output)."""
    import onnxruntime as ort

    data = model if isinstance(model, bytes) else model.SerializeToString()
    s = ort.InferenceSession(data, providers=["CPUExecutionProvider"])
    (name,) = [i.name for i in s.get_inputs()]
    return np.asarray(s.run(None, {name: x})[0])
