"""Unsupported and hostile ONNX files: one line naming the problem, exit 2, no file written."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import onnx
import pytest
from click.testing import CliRunner
from onnx import TensorProto, helper

from abfcert.cli.main import cli

from .candidates import kinematic_template, write_json
from .graphs import chain_model

W1 = np.arange(15, dtype=np.float64).reshape(5, 3) / 10
B1 = np.zeros(5)
W2 = np.ones((1, 5)) / 5
GOOD = [("Gemm", W1, B1, {"transB": 1}), ("Tanh",), ("Gemm", W2, np.zeros(1), {"transB": 1})]


def _graph(nodes: list[Any], inits: list[Any], *, opset: int = 13, **kw: Any) -> onnx.ModelProto:
    g = helper.make_graph(
        nodes,
        "g",
        [helper.make_tensor_value_info("x", TensorProto.DOUBLE, ["N", 3])],
        [helper.make_tensor_value_info("y", TensorProto.DOUBLE, ["N", 1])],
        initializer=inits,
    )
    m = helper.make_model(g, opset_imports=[helper.make_opsetid("", opset)], **kw)
    m.ir_version = 7
    return m


def _t(name: str, value: Any) -> Any:
    return onnx.numpy_helper.from_array(np.asarray(value, dtype=np.float64), name)


def _gemm(x: str, w: str, b: str, out: str) -> Any:
    return helper.make_node("Gemm", [x, w, b], [out], name=out, transB=1)


def _inits() -> list[Any]:
    return [_t("W1", W1), _t("B1", B1), _t("W2", W2), _t("B2", np.zeros(1))]


def _external() -> onnx.ModelProto:
    m = chain_model(GOOD, 3, 1)
    t = m.graph.initializer[0]
    t.ClearField("raw_data")
    t.data_location = TensorProto.EXTERNAL
    e = t.external_data.add()
    e.key, e.value = "location", "/etc/passwd"
    return m


def _huge() -> onnx.ModelProto:
    m = chain_model(GOOD, 3, 1)
    t = m.graph.initializer[0]
    del t.dims[:]
    t.dims.extend([100_000, 100_000])
    return m


def _short_data() -> onnx.ModelProto:
    m = chain_model(GOOD, 3, 1)
    m.graph.initializer[0].raw_data = b"\x00" * 8
    return m


def _nan() -> onnx.ModelProto:
    w = W1.copy()
    w[2, 1] = np.nan
    return chain_model([("Gemm", w, B1, {"transB": 1}), *GOOD[1:]], 3, 1)


def _cycle() -> onnx.ModelProto:
    return _graph(
        [
            helper.make_node("Add", ["x", "b"], ["a"], name="A"),
            helper.make_node("Tanh", ["a"], ["b"], name="B"),
            _gemm("b", "W1", "B1", "h"),
            _gemm("h", "W2", "B2", "y"),
        ],
        _inits(),
    )


def _detached_cycle() -> onnx.ModelProto:
    m = chain_model(GOOD, 3, 1)
    m.graph.node.extend(
        [
            helper.make_node("Tanh", ["d"], ["c"], name="C"),
            helper.make_node("Tanh", ["c"], ["d"], name="D"),
        ]
    )
    return m


def _branch() -> onnx.ModelProto:
    return _graph(
        [
            _gemm("x", "W1", "B1", "h"),
            helper.make_node("Tanh", ["h"], ["t"], name="T"),
            helper.make_node("Relu", ["h"], ["r"], name="R"),
            helper.make_node("Add", ["t", "r"], ["s"], name="S"),
            _gemm("s", "W2", "B2", "y"),
        ],
        _inits(),
    )


def _subgraph() -> onnx.ModelProto:
    m = chain_model(GOOD, 3, 1)
    branch = helper.make_graph(
        [], "b", [], [helper.make_tensor_value_info("y", TensorProto.DOUBLE, [1])]
    )
    m.graph.node.append(
        helper.make_node("If", ["x"], ["z"], name="if", then_branch=branch, else_branch=branch)
    )
    return m


def _custom_domain() -> onnx.ModelProto:
    m = chain_model(GOOD, 3, 1)
    m.graph.node[1].domain = "com.example"
    return m


def _functions() -> onnx.ModelProto:
    m = chain_model(GOOD, 3, 1)
    m.functions.append(
        helper.make_function("local", "f", ["a"], ["b"], [], [helper.make_opsetid("", 13)])
    )
    return m


MODELS: dict[str, tuple[Any, str]] = {
    "leaky-relu": (
        chain_model([GOOD[0], ("LeakyRelu",), GOOD[2]], 3, 1),
        "node 'n1' (LeakyRelu) is not supported",
    ),
    "softmax": (chain_model([*GOOD, ("Softmax",)], 3, 1), "node 'n3' (Softmax) is not supported"),
    "conv": (
        chain_model([("Conv", np.ones((1, 1, 1))), *GOOD], 3, 1),
        "node 'n0' (Conv) is not supported",
    ),
    "external-data": (_external(), "refers to external data"),
    "huge-dims": (_huge(), "more than 4,000,000 elements"),
    "short-data": (_short_data(), "wrong shape"),
    "nan": (_nan(), "NaN or infinite"),
    "cycle": (_cycle(), "second non-constant input"),
    "detached-cycle": (_detached_cycle(), "is not on the path"),
    "branch": (_branch(), "used by 2 nodes"),
    "wrong-shapes": (
        chain_model(
            [GOOD[0], GOOD[1], ("Gemm", np.ones((1, 4)), np.zeros(1), {"transB": 1})], 3, 1
        ),
        "wrong shapes",
    ),
    "subgraph": (_subgraph(), "holds a subgraph"),
    "custom-domain": (_custom_domain(), "from domain 'com.example'"),
    "functions": (_functions(), "defines local functions"),
    "old-opset": (chain_model(GOOD, 3, 1, opset=9), "uses opset 9"),
    "gemm-alpha": (
        chain_model([("Gemm", W1, B1, {"transB": 1, "alpha": 2.0}), *GOOD[1:]], 3, 1),
        "alpha or beta",
    ),
    "div-by-value": (
        chain_model([("Sub_from", [1.0, 1.0, 1.0]), ("Reciprocal",), *GOOD], 3, 1),
        "(Reciprocal) is not supported",
    ),
    "activation-first": (chain_model([("Tanh",), *GOOD], 3, 1), "(Tanh): no Gemm or MatMul layer"),
    "two-activations": (
        chain_model([*GOOD[:2], ("Relu",), GOOD[2]], 3, 1),
        "not supported at this position",
    ),
    "relu-barrier": (chain_model([GOOD[0], ("Relu",), GOOD[2]], 3, 1), "not C¹"),
    "pow-3": (chain_model([GOOD[0], ("Pow", 3.0), GOOD[2]], 3, 1), "only Pow(t, 2)"),
    "no-layers": (chain_model([("Tanh",)], 3, 1), "no Gemm or MatMul layer"),
}


def _invoke(
    tmp: Path, barrier: bytes, template: Any = None, controller: bytes | None = None
) -> Any:
    (tmp / "b.onnx").write_bytes(barrier)
    args = ["import", "onnx", "--barrier", str(tmp / "b.onnx")]
    if controller is not None:
        (tmp / "c.onnx").write_bytes(controller)
        args += ["--controller", str(tmp / "c.onnx")]
    if template is None:
        template = kinematic_template()
        template["controller"] = {"kind": "analytic", "laws": {"a": "0", "delta": "0"}}
    args += ["--template", str(write_json(tmp / "t.json", template)), "-o", str(tmp / "out.json")]
    return CliRunner().invoke(cli, args)


def _refused(res: Any, tmp: Path, needle: str) -> None:
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), res.output
    assert needle in lines[0]
    assert not (tmp / "out.json").exists()


@pytest.mark.parametrize("name", sorted(MODELS))
def test_refused_models(tmp_path: Path, name: str) -> None:
    model, needle = MODELS[name]
    _refused(_invoke(tmp_path, model.SerializeToString()), tmp_path, needle)


@pytest.mark.parametrize(
    ("data", "needle"),
    [
        (b"\x08\x07\x12\xff\xff\xff", "is not an ONNX model"),
        (b"", "is not an ONNX model (no graph)"),
    ],
)
def test_garbage(tmp_path: Path, data: bytes, needle: str) -> None:
    _refused(_invoke(tmp_path, data), tmp_path, needle)


def _controller(*suffix: tuple[Any, ...]) -> bytes:
    m = chain_model(
        [GOOD[0], ("Relu",), ("Gemm", np.ones((2, 5)), np.zeros(2), {"transB": 1}), *suffix], 3, 2
    )
    return m.SerializeToString()


def _mlp_template(**controller: Any) -> dict[str, Any]:
    t = kinematic_template()
    t["controller"].update(controller)
    return t


TEMPLATES: dict[str, tuple[dict[str, Any], bytes | None, str]] = {
    "layers-in-template": (_mlp_template(layers=[]), _controller(), "must not have layers"),
    "offset-twice": (
        _mlp_template(
            inputs=[{"source": "d_e"}, {"source": "theta_e"}, {"source": "v", "offset": 30.0}]
        ),
        chain_model(
            [
                ("Sub", [0.0, 0.0, 30.0]),
                GOOD[0],
                ("Relu",),
                ("Gemm", np.ones((2, 5)), np.zeros(2), {"transB": 1}),
            ],
            3,
            2,
        ).SerializeToString(),
        "keep one of them",
    ),
    "too-few-inputs": (_mlp_template(inputs=[{"source": "d_e"}]), _controller(), "lists 1 inputs"),
    "missing-controller": (_mlp_template(), None, "give its ONNX (--controller)"),
    "narrow-clip": (
        _mlp_template(),
        _controller(("Clip", -1.0, 1.0)),
        "inside the actuator box of a",
    ),
    "unknown-source": (
        _mlp_template(inputs=[{"source": "d_e"}, {"source": "theta_e"}, {"source": "speed"}]),
        _controller(),
        "controller.inputs[2].source",
    ),
}


@pytest.mark.parametrize("name", sorted(TEMPLATES))
def test_refused_templates(tmp_path: Path, name: str) -> None:
    template, controller, needle = TEMPLATES[name]
    barrier = chain_model(GOOD, 3, 1).SerializeToString()
    _refused(_invoke(tmp_path, barrier, template, controller), tmp_path, needle)


def test_template_that_is_not_an_object(tmp_path: Path) -> None:
    barrier = chain_model(GOOD, 3, 1).SerializeToString()
    _refused(_invoke(tmp_path, barrier, [1, 2]), tmp_path, "must be a JSON object")


def test_missing_extra_is_one_line() -> None:
    """Without onnx installed, `abfcert import` names the extra instead of a traceback."""
    import subprocess
    import sys

    code = (
        "import sys; sys.modules['onnx'] = None\n"
        "from abfcert.cli.main import main\n"
        "sys.argv = ['abfcert', 'import', 'onnx', '--barrier', 'b.onnx']\n"
        "main()\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2, res.stderr
    assert res.stderr.strip().splitlines() == [res.stderr.strip()]
    assert "needs an extra" in res.stderr and "Traceback" not in res.stderr


def test_corrupted_files_fail_only_with_input_errors() -> None:
    """Random byte flips and truncations of a valid file: read, or refused as bad input."""
    from abfcert.errors import InputError
    from abfcert.exchange.onnx_import import read_onnx_network

    rng = np.random.default_rng(18)
    suffix = [("Tanh",), ("Mul", [3.0, 0.5]), ("Clip", -5.0, 5.0)]
    model = chain_model(
        [
            ("Sub", [0.0, 0.0, 30.0]),
            ("Div", [1.0, 2.0, 4.0]),
            GOOD[0],
            ("Relu",),
            ("Gemm", np.ones((2, 5)), np.zeros(2), {"transB": 1}),
            *suffix,
        ],
        3,
        2,
        constant_nodes=True,
    )
    data = model.SerializeToString()
    outcomes = {"read": 0, "refused": 0}
    for _ in range(400):
        d = bytearray(data)
        for _ in range(int(rng.integers(1, 4))):
            d[int(rng.integers(len(d)))] = int(rng.integers(256))
        if rng.random() < 0.2:
            d = d[: int(rng.integers(len(d)))]
        try:
            read_onnx_network(bytes(d), "f", role="controller")
            outcomes["read"] += 1
        except InputError as exc:
            assert "\n" not in exc.one_line()
            outcomes["refused"] += 1
    assert outcomes["read"] and outcomes["refused"]
