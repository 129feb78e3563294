"""``abfcert import onnx``: ONNX networks + a template → a candidate (bytes, validated).

Nothing here evaluates a network: the ONNX files are parsed (:mod:`model_file`), walked as a
chain (:mod:`chain`), read as MLPs (:mod:`mlp_import`) and written into the template
(:mod:`template`). The result is validated exactly as ``abfcert check`` would load it
(schema, then the expression compiler), so a written candidate is one the checker accepts.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from abfcert.exchange.chain import build_chain
from abfcert.exchange.mlp_import import Network, read_network
from abfcert.exchange.model_file import MAX_ONNX_BYTES, parse_model
from abfcert.exchange.template import check_clip, check_template, fill, template_squash
from abfcert.schema import load_candidate, parse_json, read_bytes, sha256_hex


@dataclass(frozen=True)
class Imported:
    candidate: bytes
    barrier: Network
    controller: Network | None
    notes: list[str] = field(default_factory=list)


def read_onnx_network(data: bytes, what: str, **kw: object) -> Network:
    """ONNX bytes read as an MLP (see :func:`abfcert.exchange.mlp_import.read_network`)."""
    return read_network(build_chain(parse_model(data, what), what), what, **kw)  # type: ignore[arg-type]


def import_onnx(
    template: str | Path, barrier: str | Path, controller: str | Path | None = None
) -> Imported:
    """The candidate built from ``template`` and the ONNX networks."""
    t = check_template(parse_json(read_bytes(template, what="template"), what="template"))
    b_data = read_bytes(barrier, what="barrier ONNX", limit=MAX_ONNX_BYTES)
    b_net = read_onnx_network(b_data, "barrier ONNX", role="barrier")
    c_net = c_data = None
    if controller is not None:
        c_data = read_bytes(controller, what="controller ONNX", limit=MAX_ONNX_BYTES)
        c_net = read_onnx_network(
            c_data, "controller ONNX", role="controller", template_squash=template_squash(t)
        )
    c = fill(t, b_net, c_net)
    prov = c.setdefault("provenance", {})
    if isinstance(prov, dict):
        prov.setdefault("created_by", "abfcert import onnx")
        settings = prov.setdefault("settings", {})
        if isinstance(settings, dict):  # the schema names a malformed one below
            settings["onnx.barrier_sha256"] = sha256_hex(b_data)
            if c_data is not None:
                settings["onnx.controller_sha256"] = sha256_hex(c_data)
    data = (json.dumps(c, indent=1, allow_nan=False) + "\n").encode()
    cand = load_candidate(data)
    check_clip(cand, c_net)
    from abfcert.check.problem import compile_candidate

    compile_candidate(cand)  # equations parse and compile, as the checker will need them
    notes = [f"barrier: {n}" for n in b_net.notes]
    notes += [f"controller: {n}" for n in (c_net.notes if c_net else [])]
    if c_net is not None and c_net.clip is not None:
        notes.append("controller: the final Clip contains the actuator box and was dropped")
    return Imported(data, b_net, c_net, notes)
