"""A small ONNX graph builder: float64 constants, fresh names, one model at the end.

Every tensor is float64, so an exported graph holds the candidate's numbers exactly. Opset 13
and IR version 7 keep the files readable by older runtimes and verifiers (onnx2pytorch,
auto_LiRPA); every operator used here has had the same semantics since opset 13.
"""

from __future__ import annotations

from typing import Any

import numpy as np

OPSET = 13
IR_VERSION = 7
Batch = int | str  # a fixed batch size, or the name of a symbolic one


class GraphBuilder:
    """Nodes and initializers of one graph, with unique names."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.nodes: list[Any] = []
        self.initializers: list[Any] = []
        self._count = 0
        self._consts: dict[tuple[bytes, tuple[int, ...], str], str] = {}

    def fresh(self, stem: str) -> str:
        self._count += 1
        return f"{stem}_{self._count}"

    def const(self, value: Any, stem: str = "c") -> str:
        """A float64 initializer (equal constants share one)."""
        from onnx import numpy_helper

        arr = np.ascontiguousarray(np.asarray(value, dtype=np.float64))
        return self._initializer(arr, stem, numpy_helper)

    def ints(self, value: Any, stem: str = "i") -> str:
        """An int64 initializer (indices, axes)."""
        from onnx import numpy_helper

        arr = np.ascontiguousarray(np.asarray(value, dtype=np.int64))
        return self._initializer(arr, stem, numpy_helper)

    def _initializer(self, arr: np.ndarray, stem: str, numpy_helper: Any) -> str:
        key = (arr.tobytes(), arr.shape, arr.dtype.str)
        if key not in self._consts:
            name = self.fresh(stem)
            self.initializers.append(numpy_helper.from_array(arr, name))
            self._consts[key] = name
        return self._consts[key]

    def op(
        self,
        op_type: str,
        *inputs: str,
        stem: str | None = None,
        out: str | None = None,
        **attrs: Any,
    ) -> str:
        """Append ``op_type(inputs)`` and return its output's name (``out`` if given)."""
        from onnx import helper

        out = out or self.fresh(stem or op_type.lower())
        self.nodes.append(helper.make_node(op_type, list(inputs), [out], name=out, **attrs))
        return out

    def model(
        self,
        inputs: list[tuple[str, list[Batch]]],
        outputs: list[tuple[str, list[Batch]]],
        doc: str,
    ) -> Any:
        """The model with float64 graph inputs and outputs of the given shapes."""
        from onnx import TensorProto, helper

        def info(name: str, shape: list[Batch]) -> Any:
            return helper.make_tensor_value_info(name, TensorProto.DOUBLE, shape)

        graph = helper.make_graph(
            self.nodes,
            self.name,
            [info(n, s) for n, s in inputs],
            [info(n, s) for n, s in outputs],
            initializer=self.initializers,
            doc_string=doc,
        )
        m = helper.make_model(
            graph, opset_imports=[helper.make_opsetid("", OPSET)], producer_name="abfcert"
        )
        m.ir_version = IR_VERSION
        return m
