"""Small candidates and templates for the exchange tests."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from builders import custom_candidate, layer

ROOT = Path(__file__).resolve().parents[2]
KINEMATIC = ROOT / "certificates" / "kinematic"


def mlp_loop(cells: int = 16) -> dict[str, Any]:
    """A 2-D loop with a tanh-squashed MLP controller reading a disturbance, a normalised tanh
    barrier and a disturbance in f; at 16×16 it has certified, undecided and violated cells."""
    return custom_candidate(
        equations={"x": "-y + u + w", "y": "x - 0.5*y"},
        states=["x", "y"],
        controls=[{"name": "u", "lo": -0.4, "hi": 0.4}],
        controller={
            "kind": "mlp",
            "inputs": [
                {"source": "x"},
                {"source": "y", "offset": 0.25, "scale": 2.0},
                {"source": "w"},
            ],
            "layers": [
                layer(
                    [[0.3, -1.2, 0.8], [1.1, 0.4, -0.6], [-0.7, 0.9, 0.2], [0.5, 0.5, -1.0]],
                    [0.1, -0.2, 0.0, 0.3],
                    "tanh",
                ),
                layer([[0.5, -1.0, 0.25, 0.75]], [0.05], "identity"),
            ],
            "output": {"squash": "tanh", "low": [-0.5], "high": [0.5]},
            "controls": ["u"],
        },
        barrier={
            "inputs": [{"source": "x", "scale": 1.5}, {"source": "y", "offset": 0.1}],
            "layers": [
                layer([[1.0, 0.2], [-0.3, 1.0], [0.5, 0.5]], [0.0, 0.1, -0.1], "tanh"),
                layer([[-1.0, -1.0, -0.5]], [0.2], "identity"),
            ],
        },
        domain=([-2.0, -2.0], [2.0, 2.0]),
        cells=[cells, cells],
        unsafe=[{"dims": ["x"], "lo": [1.8], "hi": [2.0]}],
        initial=[{"dims": ["x", "y"], "lo": [-0.1, -0.1], "hi": [0.1, 0.1]}],
        disturbances=[{"name": "w", "lo": -0.1, "hi": 0.1}],
    )


def kinematic_template() -> dict[str, Any]:
    """The shipped kinematic candidate without its networks (controller reads the states)."""
    c = json.loads((KINEMATIC / "candidate.json").read_text())
    c.pop("barrier")
    c.pop("samples")
    c["controller"] = {
        "kind": "mlp",
        "inputs": [{"source": s} for s in ("d_e", "theta_e", "v")],
        "controls": ["a", "delta"],
    }
    return c


def write_json(path: Path, obj: Any) -> Path:
    path.write_text(json.dumps(obj))
    return path
