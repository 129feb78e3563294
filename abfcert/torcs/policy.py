"""The exported policy: an MLP controller in the candidate's JSON format, evaluated in numpy.

Format (the candidate schema's controller section)::

    {"kind": "mlp",
     "inputs": [{"source": "d_e", "offset": 0.0, "scale": 2.0}, ...],
     "layers": [{"weights": [[...]], "bias": [...], "activation": "relu"}, ...],
     "output": {"squash": "tanh", "low": [...], "high": [...]},
     "controls": ["steer", "accel"]}

Network input ``z_i = (signal_i - offset_i) / scale_i``; each layer ``z <- act(W z + b)`` with
``W`` stored out x in; then ``action_j = low_j + (tanh(y_j) + 1) (high_j - low_j) / 2``, clipped
to ``[low_j, high_j]``. All arithmetic is float64, on the float64 values in the file.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from abfcert.errors import InputError

ACTIVATIONS = ("relu", "identity", "tanh")
MAX_WIDTH = 4096
MAX_LAYERS = 16


@dataclass(frozen=True)
class MlpPolicy:
    """A validated MLP controller."""

    sources: tuple[str, ...]
    offsets: np.ndarray
    scales: np.ndarray
    weights: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]
    activations: tuple[str, ...]
    low: np.ndarray
    high: np.ndarray
    controls: tuple[str, ...]

    def act(self, signals: np.ndarray) -> np.ndarray:
        """Actions for a batch ``(n, len(sources))`` (or one ``(len(sources),)`` row)."""
        x = np.asarray(signals, dtype=np.float64)
        one = x.ndim == 1
        z = (np.atleast_2d(x) - self.offsets) / self.scales
        for w, b, a in zip(self.weights, self.biases, self.activations, strict=True):
            z = z @ w.T + b
            if a == "relu":
                z = np.maximum(z, 0.0)
            elif a == "tanh":
                z = np.tanh(z)
        u = self.low + (np.tanh(z) + 1.0) * (self.high - self.low) / 2.0
        u = np.clip(u, self.low, self.high)
        return u[0] if one else u

    def to_json(self) -> dict[str, Any]:
        return {
            "kind": "mlp",
            "inputs": [
                {"source": s, "offset": float(o), "scale": float(c)}
                for s, o, c in zip(self.sources, self.offsets, self.scales, strict=True)
            ],
            "layers": [
                {"weights": w.tolist(), "bias": b.tolist(), "activation": a}
                for w, b, a in zip(self.weights, self.biases, self.activations, strict=True)
            ],
            "output": {"squash": "tanh", "low": self.low.tolist(), "high": self.high.tolist()},
            "controls": list(self.controls),
        }


def _finite_array(value: Any, what: str, ndim: int) -> np.ndarray:
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError("must be a rectangular array of numbers", field=what) from None
    if a.ndim != ndim or a.size == 0:
        raise InputError(f"must be a non-empty {ndim}-D array", field=what)
    if not np.all(np.isfinite(a)):
        raise InputError("must be finite (NaN and Inf are refused)", field=what)
    return a


def _need(d: Any, key: str, where: str) -> Any:
    if not isinstance(d, dict) or key not in d:
        raise InputError(f"missing {key!r}", field=where)
    return d[key]


def from_json(doc: Any) -> MlpPolicy:
    """Validate a controller document (shapes, finiteness, activations) into a policy."""
    if _need(doc, "kind", "controller") != "mlp":
        raise InputError("only kind 'mlp' is supported", field="controller.kind")
    inputs = _need(doc, "inputs", "controller")
    if not isinstance(inputs, list) or not inputs:
        raise InputError("must be a non-empty list", field="controller.inputs")
    sources = tuple(str(_need(i, "source", "controller.inputs")) for i in inputs)
    offsets = _finite_array(
        [_need(i, "offset", "controller.inputs") for i in inputs], "controller.inputs.offset", 1
    )
    scales = _finite_array(
        [_need(i, "scale", "controller.inputs") for i in inputs], "controller.inputs.scale", 1
    )
    if np.any(scales == 0):
        raise InputError("scales must be non-zero", field="controller.inputs.scale")
    layers = _need(doc, "layers", "controller")
    if not isinstance(layers, list) or not 1 <= len(layers) <= MAX_LAYERS:
        raise InputError(f"must hold 1..{MAX_LAYERS} layers", field="controller.layers")
    weights, biases, acts = [], [], []
    width = len(sources)
    for k, layer in enumerate(layers):
        where = f"controller.layers[{k}]"
        w = _finite_array(_need(layer, "weights", where), f"{where}.weights", 2)
        b = _finite_array(_need(layer, "bias", where), f"{where}.bias", 1)
        a = _need(layer, "activation", where)
        if a not in ACTIVATIONS:
            raise InputError(f"activation must be one of {ACTIVATIONS}", field=f"{where}")
        if w.shape[1] != width or w.shape[0] != b.shape[0] or w.shape[0] > MAX_WIDTH:
            raise InputError(f"weights {w.shape} do not fit input width {width}", field=where)
        width = w.shape[0]
        weights.append(w)
        biases.append(b)
        acts.append(str(a))
    out = _need(doc, "output", "controller")
    if _need(out, "squash", "controller.output") != "tanh":
        raise InputError("only squash 'tanh' is supported", field="controller.output.squash")
    low = _finite_array(_need(out, "low", "controller.output"), "controller.output.low", 1)
    high = _finite_array(_need(out, "high", "controller.output"), "controller.output.high", 1)
    controls = tuple(str(c) for c in _need(doc, "controls", "controller"))
    if not (len(low) == len(high) == len(controls) == width) or np.any(low >= high):
        raise InputError(
            "low < high, one per control and per network output", field="controller.output"
        )
    return MlpPolicy(
        sources, offsets, scales, tuple(weights), tuple(biases), tuple(acts), low, high, controls
    )


def load(path: Path) -> MlpPolicy:
    """Read a policy file: the controller document itself, or a document with a
    ``controller`` key (a candidate)."""
    try:
        doc = json.loads(Path(path).read_text(), parse_constant=_refuse_constant)
    except OSError as e:
        raise InputError(f"cannot read {path}: {e.strerror}") from None
    except ValueError as e:
        raise InputError(f"{path} is not valid JSON: {e}") from None
    if isinstance(doc, dict) and "controller" in doc and "kind" not in doc:
        doc = doc["controller"]
    return from_json(doc)


def _refuse_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number")


def save(policy: MlpPolicy, path: Path, extra: dict[str, Any] | None = None) -> None:
    """Write the controller document (with optional extra top-level keys, e.g. provenance)."""
    doc = policy.to_json()
    if extra:
        doc = {**doc, **extra}
    Path(path).write_text(json.dumps(doc, allow_nan=False) + "\n")
