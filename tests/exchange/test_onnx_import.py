"""ONNX → candidate: the imported networks compute what onnxruntime computes, to 1e-12 in
float64, and float32 weights arrive exactly widened."""

from __future__ import annotations

import io
import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import onnx
import pytest
from click.testing import CliRunner

from abfcert.check.problem import Problem, compile_candidate
from abfcert.cli.main import cli
from abfcert.errors import InputError
from abfcert.exchange.onnx_import import import_onnx
from abfcert.schema import load_candidate

from .candidates import KINEMATIC, kinematic_template, mlp_loop, write_json
from .graphs import as_float64, chain_model, run

torch = pytest.importorskip("torch")

TOL = 1e-12
RNG = np.random.default_rng(18)


def _states(p: Problem, n: int = 1000) -> np.ndarray:
    return RNG.uniform(p.domain_lo, p.domain_hi, (n, p.n_dims))


def _variables(p: Problem, x: np.ndarray) -> np.ndarray:
    """The checker's variable table (states, then disturbances) at states x."""
    v = RNG.uniform(p.var_lo, p.var_hi, (x.shape[0], len(p.variables)))
    v[:, list(p.dim_columns)] = x
    return v


def _save(model: onnx.ModelProto, path: Path) -> Path:
    path.write_bytes(model.SerializeToString())
    return path


def _import(tmp: Path, barrier: Any, controller: Any = None, template: Any = None) -> Problem:
    t = write_json(tmp / "t.json", template or kinematic_template())
    b = _save(barrier, tmp / "b.onnx") if isinstance(barrier, onnx.ModelProto) else barrier
    c = _save(controller, tmp / "c.onnx") if isinstance(controller, onnx.ModelProto) else controller
    return compile_candidate(load_candidate(import_onnx(t, b, c).candidate))


class _Norm(torch.nn.Module):
    def __init__(self, offset: list[float], scale: list[float]) -> None:
        super().__init__()
        self.register_buffer("offset", torch.tensor(offset))
        self.register_buffer("scale", torch.tensor(scale))

    def forward(self, x: Any) -> Any:
        return (x - self.offset) / self.scale


class _Squash(torch.nn.Module):
    """SB3's rescaling of a tanh action onto [low, high]."""

    def __init__(self, low: list[float], high: list[float]) -> None:
        super().__init__()
        self.register_buffer("low", torch.tensor(low))
        self.register_buffer("high", torch.tensor(high))

    def forward(self, y: Any) -> Any:
        return self.low + 0.5 * (self.high - self.low) * (torch.tanh(y) + 1.0)


def _torch_nets(dtype: Any) -> tuple[Any, Any]:
    torch.manual_seed(0)
    barrier = torch.nn.Sequential(
        _Norm([0.0, 0.0, 30.0], [3.0, 1.0, 6.0]),
        torch.nn.Linear(3, 32),
        torch.nn.Tanh(),
        torch.nn.Linear(32, 1),
    ).to(dtype)
    controller = torch.nn.Sequential(
        _Norm([0.0, 0.0, 30.0], [1.0, 1.0, 1.0]),
        torch.nn.Linear(3, 24),
        torch.nn.ReLU(),
        torch.nn.Linear(24, 24),
        torch.nn.ReLU(),
        torch.nn.Linear(24, 2),
        _Squash([-3.0, -0.5], [3.0, 0.5]),
    ).to(dtype)
    return barrier, controller


def _export(net: Any, dtype: Any) -> onnx.ModelProto:
    """torch's TorchScript-based exporter (the dynamo one needs onnxscript)."""
    buf = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the exporter's deprecation notice
        torch.onnx.export(
            net,
            (torch.zeros(1, 3, dtype=dtype),),
            buf,
            dynamo=False,
            input_names=["x"],
            output_names=["y"],
            dynamic_axes={"x": {0: "N"}, "y": {0: "N"}},
        )
    return onnx.load_model_from_string(buf.getvalue())


def test_torch_float64_export_round_trip_matches_onnxruntime(tmp_path: Path) -> None:
    bt, ct = _torch_nets(torch.float64)
    b, c = _export(bt, torch.float64), _export(ct, torch.float64)
    p = _import(tmp_path, b, c)
    ctrl = p.candidate.controller
    assert [(m.offset, m.scale) for m in p.candidate.barrier.inputs] == [
        (0.0, 3.0),
        (0.0, 1.0),
        (30.0, 6.0),
    ]
    assert [m.offset for m in ctrl.inputs] == [0.0, 0.0, 30.0]  # type: ignore[union-attr]
    assert ctrl.output.squash == "tanh" and ctrl.output.low == [-3.0, -0.5]  # type: ignore[union-attr]
    x = _states(p)
    assert np.abs(p.barrier.points(x) - run(b, x)[:, 0]).max() <= TOL
    assert np.abs(p.policy.points(_variables(p, x)) - run(c, x)).max() <= TOL


def test_float32_weights_widen_exactly(tmp_path: Path) -> None:
    bt, ct = _torch_nets(torch.float32)
    b, c = _export(bt, torch.float32), _export(ct, torch.float32)
    p = _import(tmp_path, b, c)
    w = np.array(p.candidate.barrier.layers[0].weights)
    assert np.array_equal(w, bt[1].weight.detach().numpy().astype(np.float64))
    x = _states(p)
    assert np.abs(p.barrier.points(x) - run(as_float64(b), x)[:, 0]).max() <= TOL
    assert np.abs(p.policy.points(_variables(p, x)) - run(as_float64(c), x)).max() <= TOL


W1 = RNG.normal(size=(5, 3))
B1 = RNG.normal(size=5)
W2 = RNG.normal(size=(1, 5))
B2 = np.array([0.3])

FORMS = {
    "gemm-transB": [("Gemm", W1, B1, {"transB": 1}), ("Sigmoid",), ("Gemm", W2, B2, {"transB": 1})],
    "gemm": [("Gemm", W1.T, B1), ("Sigmoid",), ("Identity",), ("Gemm", W2.T, B2)],
    "matmul-add": [("MatMul", W1.T), ("Add", B1), ("Sigmoid",), ("MatMul", W2.T), ("Add", B2)],
    "no-bias": [("Flatten", {"axis": 1}), ("Gemm", W1.T, None), ("Sigmoid",), ("MatMul", W2.T)],
    "gemm-then-add": [("Gemm", W1.T), ("Add", B1), ("Sigmoid",), ("Gemm", W2.T), ("Add", B2)],
}


@pytest.mark.parametrize("form", sorted(FORMS))
@pytest.mark.parametrize("constant_nodes", [False, True])
def test_layer_forms(tmp_path: Path, form: str, constant_nodes: bool) -> None:
    m = chain_model(FORMS[form], 3, 1, constant_nodes=constant_nodes)
    p = _import(tmp_path, m, template=_analytic_template())
    x = _states(p)
    assert np.abs(p.barrier.points(x) - run(m, x)[:, 0]).max() <= TOL


def test_float16_weights(tmp_path: Path) -> None:
    m = chain_model(FORMS["gemm-transB"], 3, 1, dtype=np.float16)
    p = _import(tmp_path, m, template=_analytic_template())
    assert np.array_equal(
        np.array(p.candidate.barrier.layers[0].weights), W1.astype(np.float16).astype(np.float64)
    )


def test_softplus_matches_the_onnx_reference(tmp_path: Path) -> None:
    from onnx.reference import ReferenceEvaluator  # onnxruntime has no float64 Softplus

    m = chain_model(
        [("Gemm", W1, B1, {"transB": 1}), ("Softplus",), ("Gemm", W2, B2, {"transB": 1})], 3, 1
    )
    p = _import(tmp_path, m, template=_analytic_template())
    x = _states(p, 200)
    ref = ReferenceEvaluator(m).run(None, {"x": x})[0][:, 0]
    assert np.abs(p.barrier.points(x) - ref).max() <= TOL


def _analytic_template() -> dict[str, Any]:
    t = kinematic_template()
    t["controller"] = {"kind": "analytic", "laws": {"a": "0", "delta": "0"}}
    return t


NORMS = {
    "sub-div": ([("Sub", [0.0, 0.0, 30.0]), ("Div", [3.0, 1.0, 6.0])], (30.0, 6.0), False),
    "mul-add-exact": ([("Mul", [0.5, 1.0, 0.25]), ("Add", [0.0, 0.0, -7.5])], (30.0, 4.0), False),
    "add-first": ([("Add", [0.0, 0.0, -30.0]), ("Div", 2.0)], (30.0, 2.0), False),
    "from-constant": ([("Sub_from", [0.0, 0.0, 30.0]), ("Neg",)], (30.0, 1.0), False),
    "mul-inexact": ([("Mul", [0.3, 1.0, 0.1]), ("Add", [0.0, 0.0, -3.0])], None, True),
}


@pytest.mark.parametrize("name", sorted(NORMS))
def test_input_normalisation(tmp_path: Path, name: str) -> None:
    prefix, v_map, as_layer = NORMS[name]
    m = chain_model([*prefix, *FORMS["gemm-transB"]], 3, 1)
    p = _import(tmp_path, m, template=_analytic_template())
    inputs = p.candidate.barrier.inputs
    if v_map is not None:
        assert (inputs[2].offset, inputs[2].scale) == v_map
    assert (len(p.candidate.barrier.layers) == 3) == as_layer
    x = _states(p)
    assert np.abs(p.barrier.points(x) - run(m, x)[:, 0]).max() <= TOL


CTRL = [
    ("Gemm", W1, B1, {"transB": 1}),
    ("Relu",),
    ("Gemm", RNG.normal(size=(2, 5)), np.array([0.1, -0.2]), {"transB": 1}),
]


def _controller(suffix: list[tuple[Any, ...]]) -> onnx.ModelProto:
    return chain_model([*CTRL, *suffix], 3, 2)


def _barrier() -> onnx.ModelProto:
    return chain_model(FORMS["gemm-transB"], 3, 1)


@pytest.mark.parametrize(
    ("suffix", "output", "squash"),
    [
        ([("Tanh",), ("Mul", [3.0, 0.5])], None, ([-3.0, -0.5], [3.0, 0.5])),
        (
            [("Tanh",)],
            {"squash": "tanh", "low": [-1.0, -1.0], "high": [1.0, 1.0]},
            ([-1.0, -1.0], [1.0, 1.0]),
        ),
        (
            [],
            {"squash": "tanh", "low": [-3.0, -0.5], "high": [3.0, 0.5]},
            ([-3.0, -0.5], [3.0, 0.5]),
        ),
        # 0.1·tanh(y) + 1e-20: low/high would need 0.1 ± 1e-20, not float64: a layer then
        ([("Tanh",), ("Mul", [0.1, 0.3]), ("Add", [1e-20, 0.0])], None, None),
        ([("Tanh",)], {"squash": "none"}, None),
        ([("Tanh",), ("Mul", [3.0, 0.5]), ("Clip", -10.0, 10.0)], None, ([-3.0, -0.5], [3.0, 0.5])),
    ],
)
def test_controller_output(
    tmp_path: Path, suffix: list[Any], output: dict[str, Any] | None, squash: Any
) -> None:
    t = kinematic_template()
    if output is not None:
        t["controller"]["output"] = output
    m = _controller(suffix)
    p = _import(tmp_path, _barrier(), m, template=t)
    out = p.candidate.controller.output  # type: ignore[union-attr]
    assert (None if out.squash == "none" else (out.low, out.high)) == squash
    x = _states(p)
    ref = run(m, x)
    if not any(s[0] == "Tanh" for s in suffix) and squash is not None:
        low, high = np.array(squash[0]), np.array(squash[1])
        ref = low + (np.tanh(ref) + 1.0) * (0.5 * (high - low))  # the template's squash
    assert np.abs(p.policy.points(_variables(p, x)) - ref).max() <= TOL


def test_squash_disagreeing_with_the_template_is_refused(tmp_path: Path) -> None:
    t = kinematic_template()
    t["controller"]["output"] = {"squash": "tanh", "low": [-3.0, -0.4], "high": [3.0, 0.4]}
    with pytest.raises(InputError, match="template's squash"):
        _import(tmp_path, _barrier(), _controller([("Tanh",), ("Mul", [3.0, 0.5])]), template=t)


def _cli(*args: str) -> Any:
    return CliRunner().invoke(cli, list(args), catch_exceptions=False)


@pytest.mark.parametrize("case", ["kinematic", "mlp_loop"])
def test_cli_export_then_import_gives_the_networks_back(tmp_path: Path, case: str) -> None:
    src = (
        KINEMATIC / "candidate.json"
        if case == "kinematic"
        else write_json(tmp_path / "c.json", mlp_loop())
    )
    d = tmp_path / "onnx"
    assert _cli("export", "onnx", str(src), "-o", str(d)).exit_code == 0
    r = _cli(
        "import",
        "onnx",
        "--barrier",
        str(d / "barrier.onnx"),
        "--controller",
        str(d / "controller.onnx"),
        "--template",
        str(d / "template.json"),
        "-o",
        str(tmp_path / "back.json"),
    )
    assert r.exit_code == 0, r.output
    a = load_candidate(src.read_bytes()).model_dump()
    b = load_candidate((tmp_path / "back.json").read_bytes()).model_dump()
    assert a.pop("provenance")["settings"].items() <= b.pop("provenance")["settings"].items()
    assert a == b  # networks, normalisation and squash bit for bit


def test_analytic_controller_needs_only_the_barrier(tmp_path: Path) -> None:
    from cases import kinematic_stanley

    src = write_json(tmp_path / "c.json", kinematic_stanley())
    d = tmp_path / "onnx"
    assert _cli("export", "onnx", str(src), "-o", str(d)).exit_code == 0
    assert not (d / "controller.onnx").exists()
    r = _cli(
        "import",
        "onnx",
        "--barrier",
        str(d / "barrier.onnx"),
        "--template",
        str(d / "template.json"),
        "-o",
        str(tmp_path / "b.json"),
    )
    assert r.exit_code == 0, r.output
    back = load_candidate((tmp_path / "b.json").read_bytes())
    assert back.barrier == load_candidate(json.dumps(kinematic_stanley()).encode()).barrier
