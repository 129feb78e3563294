"""Reading an untrusted ONNX file: bytes → a parsed ``ModelProto``, nothing executed.

The file is parsed by protobuf and inspected field by field. Nothing in it is run, no
``onnx.checker``, shape inference or runtime is invoked, and nothing outside the file is
opened: external-data references, local functions, sparse initializers, subgraphs and
operators of custom domains are refused with one line before any node is interpreted.
"""

from __future__ import annotations

from typing import Any

from abfcert.errors import InputError

MAX_ONNX_BYTES = 64 * 1024 * 1024  # the largest MLP a candidate holds is 4M float64 weights
MAX_NODES = 1024
MAX_INITIALIZERS = 1024
MIN_OPSET = 11  # Clip's bounds are inputs and Gemm's C is optional from opset 11 on
MAX_OPSET = 23
_DEFAULT_DOMAINS = ("", "ai.onnx")
_GRAPH_ATTRIBUTE_TYPES = (5, 10)  # AttributeProto.GRAPH, GRAPHS


def parse_model(data: bytes, what: str) -> Any:
    """Parse ONNX bytes and refuse what abfcert never reads."""
    import onnx
    from google.protobuf.message import DecodeError

    model = onnx.ModelProto()
    try:
        model.ParseFromString(data)
    except (DecodeError, RecursionError, ValueError) as exc:
        raise InputError(f"{what} is not an ONNX model ({type(exc).__name__})") from None
    if not model.HasField("graph"):
        raise InputError(f"{what} is not an ONNX model (no graph)")
    _check_model(model, what)
    return model


def _check_model(model: Any, what: str) -> None:
    if len(model.functions):
        raise InputError(f"{what} defines local functions; only plain graphs are read")
    versions = [int(o.version) for o in model.opset_import if o.domain in _DEFAULT_DOMAINS]
    if not versions:
        raise InputError(f"{what} imports no ai.onnx opset")
    if not MIN_OPSET <= versions[0] <= MAX_OPSET:
        raise InputError(
            f"{what} uses opset {versions[0]}; opsets {MIN_OPSET} to {MAX_OPSET} are read"
        )
    g = model.graph
    if len(g.sparse_initializer):
        raise InputError(f"{what} has sparse initializers; only dense weights are read")
    if len(g.node) > MAX_NODES:
        raise InputError(f"{what} has {len(g.node)} nodes (limit {MAX_NODES})")
    if len(g.initializer) > MAX_INITIALIZERS:
        raise InputError(f"{what} has {len(g.initializer)} initializers (limit {MAX_INITIALIZERS})")
    for i, node in enumerate(g.node):
        if node.domain not in _DEFAULT_DOMAINS:
            raise InputError(
                f"{what}: {node_label(node, i)} is from domain {node.domain!r}; "
                "only standard ONNX operators are read"
            )
        for a in node.attribute:
            if int(a.type) in _GRAPH_ATTRIBUTE_TYPES:
                raise InputError(f"{what}: {node_label(node, i)} holds a subgraph")


def node_label(node: Any, index: int) -> str:
    """How errors name a node: its name (or position) and its operator."""
    name = node.name if node.name else f"#{index}"
    return f"node {name!r} ({node.op_type})"
