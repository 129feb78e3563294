"""The candidate template: everything that is not a network, filled in with ONNX networks.

A template is a candidate JSON document (``schemas/candidate.schema.json``) without network
weights:

* ``controller`` is ``{"kind": "mlp", "inputs": [{"source": ...}, ...], "controls": [...]}``
  with an optional ``output`` (``{"squash": "tanh", "low": [...], "high": [...]}`` or
  ``{"squash": "none"}``) and no ``layers`` — or a complete analytic controller, in which case
  no controller ONNX is read;
* ``barrier`` is optional; if given it is ``{"inputs": [...]}`` over the domain dimensions in
  order, without ``layers``;
* input ``offset``/``scale`` in the template apply when the ONNX has no normalisation of its
  own (the network then reads normalised inputs); giving both is refused as ambiguous.

The ONNX files fill in the layers, the input normalisation found at the graph input, and the
tanh squash found at the controller's output.
"""

from __future__ import annotations

import json
from typing import Any

from abfcert.errors import InputError
from abfcert.exchange.mlp_import import Network
from abfcert.schema.candidate import Candidate, MLPController


def check_template(t: Any) -> dict[str, Any]:
    """The template as a dict, refused early when it already holds networks."""
    if not isinstance(t, dict):
        raise InputError("the template must be a JSON object (a candidate without networks)")
    ctrl = t.get("controller")
    if not isinstance(ctrl, dict):
        raise InputError("the template needs a controller", field="template.controller")
    if ctrl.get("kind") == "mlp" and "layers" in ctrl:
        raise InputError(
            "the template's controller must not have layers (they come from the ONNX file)",
            field="template.controller.layers",
        )
    b = t.get("barrier")
    if b is not None and (not isinstance(b, dict) or set(b) - {"inputs"}):
        raise InputError(
            "the template's barrier may only give inputs (the layers come from the ONNX file)",
            field="template.barrier",
        )
    return t


def template_squash(t: dict[str, Any]) -> Any:
    """What the template says about the controller's squash: bounds, ``"none"`` or None."""
    out = t["controller"].get("output")
    if not isinstance(out, dict):
        return None
    if out.get("squash") == "tanh":
        low, high = out.get("low"), out.get("high")
        if not (isinstance(low, list) and isinstance(high, list)):
            return None  # malformed bounds are left for the schema to name precisely
        if not all(type(x) in (int, float) for x in [*low, *high]):
            return None
        return [float(x) for x in low], [float(x) for x in high]
    return "none" if out.get("squash") in ("none", None) else None


def _inputs(given: Any, net: Network, field: str) -> list[dict[str, Any]]:
    if not isinstance(given, list):
        raise InputError('inputs must be a list of {"source": ...}', field=field)
    if len(given) != net.n_in:
        raise InputError(
            f"the template lists {len(given)} inputs but the ONNX network reads {net.n_in}",
            field=field,
        )
    out = []
    for k, m in enumerate(given):
        if not isinstance(m, dict) or "source" not in m:
            raise InputError("each input needs a source", field=f"{field}[{k}]")
        entry = dict(m)
        if net.normalisation is not None:
            if entry.get("offset", 0.0) != 0.0 or entry.get("scale", 1.0) != 1.0:
                raise InputError(
                    "the template gives an offset/scale and the ONNX normalises its input too; "
                    "keep one of them",
                    field=f"{field}[{k}]",
                )
            entry["offset"], entry["scale"] = net.normalisation[k]
        out.append(entry)
    return out


def fill(t: dict[str, Any], barrier: Network, controller: Network | None) -> dict[str, Any]:
    """The template with the networks filled in (not yet validated)."""
    c: dict[str, Any] = json.loads(json.dumps(t))  # a deep copy that stays plain JSON
    dims = c.get("domain", {}).get("dims") if isinstance(c.get("domain"), dict) else None
    if not isinstance(dims, list):
        raise InputError("the template needs a domain with dims", field="template.domain")
    if barrier.n_out != 1:
        raise InputError(f"the barrier ONNX has {barrier.n_out} outputs; B is a scalar")
    b_inputs = (c.get("barrier") or {}).get("inputs", [{"source": d} for d in dims])
    c["barrier"] = {
        "inputs": _inputs(b_inputs, barrier, "template.barrier.inputs"),
        "layers": barrier.layer_dicts(),
    }
    ctrl: dict[str, Any] = c["controller"]
    if controller is None:
        if ctrl.get("kind") == "mlp":
            raise InputError("the template's controller is an MLP: give its ONNX (--controller)")
        return c
    if ctrl.get("kind") != "mlp":
        raise InputError(
            "a controller ONNX was given but the template's controller is not an MLP",
            field="template.controller.kind",
        )
    controls = ctrl.get("controls")
    if not isinstance(controls, list) or len(controls) != controller.n_out:
        raise InputError(
            f"the controller ONNX has {controller.n_out} outputs; the template's "
            "controller.controls must name one control per output, in order",
            field="template.controller.controls",
        )
    ctrl["inputs"] = _inputs(ctrl.get("inputs") or [], controller, "template.controller.inputs")
    ctrl["layers"] = controller.layer_dicts()
    if controller.squash is not None:
        low, high = controller.squash
        ctrl["output"] = {"squash": "tanh", "low": low, "high": high}
    else:
        ctrl["output"] = {"squash": "none"}
    return c


def check_clip(c: Candidate, controller: Network | None) -> None:
    """A final Clip in the controller ONNX is dropped only if the checker's own saturation to
    the actuator box makes it a no-op: clip(clip(u, a, b), lo, hi) = clip(u, lo, hi) iff
    a ≤ lo and hi ≤ b."""
    if controller is None or controller.clip is None:
        return
    a, b = controller.clip
    assert isinstance(c.controller, MLPController)
    box = {u.name: (u.lo, u.hi) for u in c.system.controls}
    for name in c.controller.controls:
        lo, hi = box[name]
        if not (a <= lo and hi <= b):
            raise InputError(
                f"the controller ONNX clips to [{a}, {b}], inside the actuator box of {name} "
                f"[{lo}, {hi}]; the checker saturates to the actuator box itself, so only a "
                "clip that contains it can be dropped"
            )
