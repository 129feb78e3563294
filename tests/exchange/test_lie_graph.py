"""The exported (L_f B, B) graph, evaluated by onnxruntime, is the checker's point evaluation
(:func:`abfcert.check.witness.lie_points`) to 1e-9 at random points."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest
from builders import custom_candidate, layer, quadratic_barrier
from cases import (
    controller_reads_hidden,
    disturbed_linear,
    hidden_case,
    kinematic_stanley,
    stable,
)

from abfcert.check.problem import Problem, compile_candidate
from abfcert.check.witness import lie_points
from abfcert.exchange.lie_graph import input_variables, lie_graph, point_inputs
from abfcert.schema import load_candidate

from .candidates import KINEMATIC, mlp_loop
from .graphs import run

TOL = 1e-9


def _problem(c: dict[str, Any] | bytes) -> Problem:
    data = c if isinstance(c, bytes) else json.dumps(c).encode()
    return compile_candidate(load_candidate(data))


def _points(p: Problem, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.uniform(p.domain_lo, p.domain_hi, (n, p.n_dims))
    fixed = rng.uniform(p.var_lo, p.var_hi, (n, len(p.variables)))
    return x, fixed


def _compare(p: Problem, y: np.ndarray, x: np.ndarray, fixed: np.ndarray) -> None:
    ref = lie_points(p, x, fixed)
    if p.gamma is not None:
        ref = ref + p.gamma * p.barrier.points(x)
    assert np.isfinite(ref).all()
    np.testing.assert_allclose(y[:, 0], ref, rtol=TOL, atol=TOL)
    np.testing.assert_allclose(y[:, 1], p.barrier.points(x), rtol=TOL, atol=TOL)


@pytest.mark.parametrize("saturation", ["minmax", "relu"])
def test_shipped_kinematic_candidate(saturation: str) -> None:
    p = _problem((KINEMATIC / "candidate.json").read_bytes())
    g = lie_graph(p, batch="N", saturation=saturation)  # type: ignore[arg-type]
    assert [v.name for v in g.variables] == ["d_e", "theta_e", "v", "kappa"]
    x, fixed = _points(p, 2000)
    _compare(p, run(g.serialized(), point_inputs(p, x, fixed)), x, fixed)


def test_batch_one_file_as_exported() -> None:
    p = _problem(mlp_loop())
    data = lie_graph(p).serialized()  # the file export vnnlib writes: X is [1, n]
    x, fixed = _points(p, 5, seed=1)
    y = np.concatenate(
        [run(data, point_inputs(p, x[k : k + 1], fixed[k : k + 1])) for k in range(5)]
    )
    _compare(p, y, x, fixed)


def _gamma() -> dict[str, Any]:
    c = stable()
    c["condition"] = {"kind": "gamma", "gamma": 0.5}
    return c


def _signal() -> dict[str, Any]:
    """The controller reads an observed signal with its own interval (not in f)."""
    c = mlp_loop()
    c["controller"]["inputs"][2] = {"source": "s", "scale": 0.5}
    c["signals"] = [{"name": "s", "lo": -0.2, "hi": 0.3}]
    return c


def _smooth_barrier() -> dict[str, Any]:
    """softplus and sigmoid layers; powers, a quotient and a constant equation."""
    return custom_candidate(
        equations={"x": "-x**3 + y/(2 + x**2) + u", "y": "1"},
        states=["x", "y"],
        laws={"u": "-0.5*x"},
        barrier={
            "inputs": [{"source": "x", "offset": 0.1, "scale": 2.0}, {"source": "y"}],
            "layers": [
                layer([[1.0, -0.5], [0.3, 0.8]], [0.1, -0.2], "softplus"),
                layer([[0.7, -1.1], [0.2, 0.4]], [0.0, 0.3], "sigmoid"),
                layer([[-1.0, 0.5]], [0.6], "identity"),
            ],
        },
        domain=([-2.0, -2.0], [2.0, 2.0]),
        cells=[8, 8],
        unsafe=[{"dims": ["x"], "lo": [1.5], "hi": [2.0]}],
        initial=[{"dims": ["x", "y"], "lo": [-0.2, -0.2], "hi": [0.2, 0.2]}],
    )


CASES = {
    "mlp-controller": mlp_loop,
    "signal": _signal,
    "disturbances": disturbed_linear,
    "hidden-state": hidden_case,
    "controller-reads-hidden": controller_reads_hidden,
    "square-barrier": stable,
    "gamma": _gamma,
    "smooth-barrier": _smooth_barrier,
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_hand_made_candidates(name: str) -> None:
    p = _problem(CASES[name]())
    x, fixed = _points(p, 500)
    _compare(p, run(lie_graph(p, batch="N").serialized(), point_inputs(p, x, fixed)), x, fixed)


def _atan2() -> dict[str, Any]:
    return custom_candidate(
        equations={"x": "-x + 0.1*atan2(y, x + 3)", "y": "-y + 0.1*atan2(x - 3, y + 0.5)"},
        states=["x", "y"],
        barrier=quadratic_barrier(["x", "y"]),
        domain=([-1.0, -1.0], [1.0, 1.0]),
        cells=[8, 8],
        unsafe=[{"dims": ["x"], "lo": [0.9], "hi": [1.0]}],
        initial=[{"dims": ["x", "y"], "lo": [-0.2, -0.2], "hi": [0.2, 0.2]}],
    )


@pytest.mark.parametrize("case", [kinematic_stanley, _atan2])
def test_atan_through_the_onnx_reference_evaluator(case: Any) -> None:
    """onnxruntime has no float64 Atan kernel; onnx's reference evaluator runs the graph."""
    from onnx.reference import ReferenceEvaluator

    p = _problem(case())
    x, fixed = _points(p, 300)
    (y,) = ReferenceEvaluator(lie_graph(p, batch="N").model).run(
        None, {"X": point_inputs(p, x, fixed)}
    )
    _compare(p, y, x, fixed)


def test_inputs_are_dims_hidden_disturbances_signals() -> None:
    c = controller_reads_hidden()
    c["system"]["disturbances"] = [{"name": "w", "lo": -1.0, "hi": 1.0}]
    c["signals"] = [{"name": "s", "lo": 0.0, "hi": 2.0}]
    kinds = [(v.name, v.kind, v.lo, v.hi) for v in input_variables(_problem(c))]
    assert kinds == [
        ("x", "state", -2.0, 2.0),
        ("h", "hidden state", -1.0, 1.0),
        ("w", "disturbance", -1.0, 1.0),
        ("s", "signal", 0.0, 2.0),
    ]


def test_constants_keep_their_exact_values() -> None:
    """1/L and decimals become Div(p, q) of exact integers; only π is reported as rounded."""
    import onnx

    p = _problem((KINEMATIC / "candidate.json").read_bytes())
    g = lie_graph(p)
    assert g.rounded == ()
    values = {
        float(v)
        for t in g.model.graph.initializer
        if t.data_type == onnx.TensorProto.DOUBLE and list(t.dims) == [1, 1]
        for v in onnx.numpy_helper.to_array(t).reshape(-1)
    }
    assert {2251799813685248.0, 6530219459687219.0} <= values  # 1/L, for the float L = 2.9
    c = stable()
    c["system"]["equations"]["x"] = "-x + 0.001*sin(pi*y)"
    assert lie_graph(_problem(c)).rounded == (f"pi (as {np.pi!r})",)
