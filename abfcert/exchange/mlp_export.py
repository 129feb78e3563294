"""``abfcert export onnx``: a candidate's networks as ONNX files plus the template they fill.

Each network is written exactly as the candidate defines it, in float64:
``(x − offset)/scale`` (Sub/Div), ``Gemm`` + activation per layer, and for a controller with
tanh squashing ``Tanh → Add 1 → Mul half → Add low`` with ``half = (high − low)/2`` (exact).
The template is the candidate without its networks, so ``abfcert import onnx`` on the three
files gives back the same candidate (networks, normalisation and squash bit for bit).
Saturation to the actuator box is not part of the controller file: the checker applies it
from the system's control bounds, as the environment clips.
"""

from __future__ import annotations

import json
from fractions import Fraction
from typing import Any

from abfcert.errors import InputError
from abfcert.exchange.builder import GraphBuilder
from abfcert.exchange.networks import dense, normalise
from abfcert.schema import load_candidate, parse_json
from abfcert.schema.candidate import InputMap, Layer, MLPController, OutputMap


def network_model(
    name: str, inputs: list[InputMap], layers: list[Layer], output: OutputMap | None = None
) -> Any:
    """One MLP as an ONNX model ``x [batch, n_in] → y [batch, n_out]``."""
    b = GraphBuilder(name)
    x = normalise(b, "x", inputs)
    _, hs = dense(b, x, layers, softplus_op=True)
    y = hs[-1]
    if output is not None and output.squash == "tanh":
        assert output.low is not None and output.high is not None
        half = []
        for lo, hi in zip(output.low, output.high, strict=True):
            h = (hi - lo) / 2
            if Fraction(h) != (Fraction(hi) - Fraction(lo)) / 2:
                raise InputError(f"the squash half-range ({hi} − {lo})/2 is not a float64 number")
            half.append(h)
        t = b.op("Add", b.op("Tanh", y), b.const([[1.0]], "one"))
        y = b.op("Add", b.op("Mul", t, b.const([half], "half")), b.const([output.low], "low"))
    b.op("Identity", y, out="y")
    return b.model([("x", ["batch", len(inputs)])], [("y", ["batch", len(layers[-1].bias)])], name)


def export_networks(candidate: bytes) -> dict[str, bytes]:
    """``barrier.onnx``, ``controller.onnx`` (MLP controllers) and ``template.json``."""
    cand = load_candidate(candidate)
    files = {
        "barrier.onnx": network_model(
            "abfcert_barrier", cand.barrier.inputs, cand.barrier.layers
        ).SerializeToString()
    }
    template = parse_json(candidate, what="candidate")
    template.pop("barrier")
    if isinstance(cand.controller, MLPController):
        ctrl = cand.controller
        files["controller.onnx"] = network_model(
            "abfcert_controller", ctrl.inputs, ctrl.layers, ctrl.output
        ).SerializeToString()
        t_ctrl = template["controller"]
        t_ctrl["inputs"] = [{"source": m.source} for m in ctrl.inputs]
        t_ctrl.pop("layers")
        t_ctrl.pop("output", None)
        if ctrl.output.squash == "none":
            # said explicitly, so a final Tanh layer is not read back as a squash
            t_ctrl["output"] = {"squash": "none"}
    files["template.json"] = (json.dumps(template, indent=1) + "\n").encode()
    return {k: bytes(v) for k, v in files.items()}
