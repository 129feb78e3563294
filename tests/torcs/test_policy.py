"""The policy JSON: validation of hostile input and the float64 evaluation it defines."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from abfcert.errors import InputError
from abfcert.torcs.policy import from_json, load, save


def doc(seed: int = 0) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    return {
        "kind": "mlp",
        "inputs": [{"source": f"s{i}", "offset": 0.5 * i, "scale": 1.0 + i} for i in range(3)],
        "layers": [
            {
                "weights": rng.normal(size=(4, 3)).tolist(),
                "bias": rng.normal(size=4).tolist(),
                "activation": "relu",
            },
            {
                "weights": rng.normal(size=(2, 4)).tolist(),
                "bias": rng.normal(size=2).tolist(),
                "activation": "identity",
            },
        ],
        "output": {"squash": "tanh", "low": [-1.0, -2.0], "high": [1.0, 3.0]},
        "controls": ["steer", "accel"],
    }


def by_hand(d: dict[str, Any], x: np.ndarray) -> np.ndarray:
    """The format's definition, written out with plain loops."""
    z = [(x[i] - inp["offset"]) / inp["scale"] for i, inp in enumerate(d["inputs"])]
    for layer in d["layers"]:
        z = [
            sum(w * v for w, v in zip(row, z, strict=True)) + b
            for row, b in zip(layer["weights"], layer["bias"], strict=True)
        ]
        if layer["activation"] == "relu":
            z = [max(v, 0.0) for v in z]
    lo, hi = d["output"]["low"], d["output"]["high"]
    return np.array(
        [
            min(max(lo[j] + (np.tanh(z[j]) + 1) * (hi[j] - lo[j]) / 2, lo[j]), hi[j])
            for j in range(len(z))
        ]
    )


@settings(max_examples=50, deadline=None)
@given(arrays(np.float64, 3, elements=st.floats(-50, 50)))
def test_evaluation_matches_the_definition(x: np.ndarray) -> None:
    d = doc()
    got = from_json(d).act(x)
    assert np.allclose(got, by_hand(d, x), rtol=1e-12, atol=1e-12)


def test_batch_equals_rows() -> None:
    p = from_json(doc(1))
    xs = np.random.default_rng(2).normal(size=(7, 3))
    assert np.array_equal(p.act(xs), np.stack([p.act(x) for x in xs]))


def test_actions_stay_in_bounds() -> None:
    p = from_json(doc())
    u = p.act(np.random.default_rng(3).normal(scale=1e3, size=(500, 3)))
    assert np.all(u >= p.low) and np.all(u <= p.high)


def test_round_trip(tmp_path: Path) -> None:
    p = from_json(doc())
    save(p, tmp_path / "p.json")
    q = load(tmp_path / "p.json")
    x = np.array([0.1, -0.2, 0.3])
    assert np.array_equal(p.act(x), q.act(x))
    assert json.loads((tmp_path / "p.json").read_text()) == p.to_json()


def test_candidate_controller_section_is_accepted(tmp_path: Path) -> None:
    (tmp_path / "c.json").write_text(json.dumps({"controller": doc()}))
    assert load(tmp_path / "c.json").controls == ("steer", "accel")


def _broken(path: str, value: Any) -> dict[str, Any]:
    d = copy.deepcopy(doc())
    target: Any = d
    keys = path.split(".")
    for k in keys[:-1]:
        target = target[int(k)] if k.isdigit() else target[k]
    last = keys[-1]
    target[int(last) if last.isdigit() else last] = value
    return d


@pytest.mark.parametrize(
    ("path", "value"),
    [
        ("kind", "cnn"),
        ("inputs", []),
        ("inputs.0.scale", 0.0),
        ("inputs.0.offset", float("nan")),
        ("layers.0.activation", "softmax"),
        ("layers.0.weights", [[1.0, 2.0]]),
        ("layers.0.weights", [[1.0, "x", 2.0]] * 4),
        ("layers.1.bias", [0.0]),
        ("layers.1.weights", [[float("inf")] * 4] * 2),
        ("output.squash", "clip"),
        ("output.low", [1.0, -2.0]),
        ("controls", ["steer"]),
        ("layers", []),
    ],
)
def test_hostile_documents_are_refused(path: str, value: Any) -> None:
    with pytest.raises(InputError):
        from_json(_broken(path, value))


def test_json_nan_is_refused(tmp_path: Path) -> None:
    text = json.dumps(doc()).replace("0.5", "NaN", 1)
    (tmp_path / "p.json").write_text(text)
    with pytest.raises(InputError):
        load(tmp_path / "p.json")
