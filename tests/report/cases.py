"""Small certified examples for the report tests, made by the real checker (fast grids)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from abfcert.check.run import check_candidate
from abfcert.check.sampled import check_sampled, emit_queries
from abfcert.check.settings import Settings
from abfcert.drivers.equations import answer
from tests.builders import custom_candidate, quadratic_barrier, to_bytes

REPO = Path(__file__).resolve().parents[2]
EXAMPLE_KEY = REPO / "certificates" / "keys" / "example-ed25519.key"
HOSTILE = "<script>alert(1)</script>"
ROTATING = {"x": "-0.2*x + 2*y", "y": "-2*x - 0.2*y + 0.6*x*x"}


def leaking_2d(cells: int = 60, **extra: Any) -> dict[str, Any]:
    """The briefs' example: a rotating flow whose x² term pushes out through the unit circle."""
    return custom_candidate(
        equations=ROTATING,
        states=["x", "y"],
        barrier=quadratic_barrier(["x", "y"]),
        domain=([-2.0, -2.0], [2.0, 2.0]),
        cells=[cells, cells],
        unsafe=[{"dims": ["x"], "lo": [1.5], "hi": [2.0]}],
        initial=[{"dims": ["x", "y"], "lo": [-0.2, -0.2], "hi": [0.2, 0.2]}],
        **extra,
    )


def sphere_3d(cells: int = 14) -> dict[str, Any]:
    return custom_candidate(
        equations={**ROTATING, "z": "-z"},
        states=["x", "y", "z"],
        barrier=quadratic_barrier(["x", "y", "z"]),
        domain=([-2.0] * 3, [2.0] * 3),
        cells=[cells] * 3,
        unsafe=[{"dims": ["x"], "lo": [1.5], "hi": [2.0]}],
        initial=[{"dims": ["x", "y", "z"], "lo": [-0.2] * 3, "hi": [0.2] * 3}],
        name="sphere3d",
    )


def hidden_2d() -> dict[str, Any]:
    """A hidden state that leaves H (ḣ = 1): the H-invariance cannot be proved → conditional."""
    return custom_candidate(
        equations={"x": "-x", "y": "-y", "h": "1"},
        states=["x", "y", "h"],
        barrier=quadratic_barrier(["x", "y"]),
        dims=["x", "y"],
        domain=([-2.0, -2.0], [2.0, 2.0]),
        cells=[24, 24],
        unsafe=[{"dims": ["x"], "lo": [1.5], "hi": [2.0]}],
        initial=[{"dims": ["x", "y"], "lo": [-0.2, -0.2], "hi": [0.2, 0.2]}],
        hidden={"dims": ["h"], "lo": [0.0], "hi": [1.0]},
        name="hidden",
    )


def line_1d() -> dict[str, Any]:
    return custom_candidate(
        equations={"x": "-x"},
        states=["x"],
        barrier=quadratic_barrier(["x"]),
        domain=([-2.0], [2.0]),
        cells=[40],
        unsafe=[{"dims": ["x"], "lo": [1.5], "hi": [2.0]}],
        initial=[{"dims": ["x"], "lo": [-0.2], "hi": [0.2]}],
        name="line",
    )


def check(candidate: dict[str, Any]) -> tuple[dict[str, Any], bytes]:
    """(statement, candidate bytes) from the interval checker."""
    data = to_bytes(candidate)
    return check_candidate(data, Settings(workers=1)).statement, data


def check_sampled_mode(candidate: dict[str, Any], tmp: Path) -> tuple[dict[str, Any], bytes]:
    """(statement, candidate bytes) from the sampled mode, answered by the equations driver."""
    candidate = {
        **candidate,
        "mode": {
            "kind": "sampled",
            "sampled": {
                "dt": 0.01,
                "jacobian_step": 1e-4,
                "accel_bound": 8.0,
                "second_order_bound": 2.0,
            },
        },
    }
    data = to_bytes(candidate)
    emit_queries(data, tmp / "queries.json")
    transitions = answer(data, (tmp / "queries.json").read_bytes())
    t_bytes = transitions.model_dump_json().encode()
    return check_sampled(data, t_bytes, Settings(workers=1, mode="sampled")).statement, data


def copy(statement: dict[str, Any]) -> dict[str, Any]:
    return json.loads(json.dumps(statement))


def with_cells(
    statement: dict[str, Any], codes: Any, lo: list[float], hi: list[float], dims: list[str]
) -> dict[str, Any]:
    """A copy of ``statement`` whose grid and per-cell decisions are ``codes`` (an nd uint8 array).

    For report tests only: the counts and regions are left as they were."""
    import base64
    import hashlib
    import zlib

    import numpy as np

    st = copy(statement)
    raw = np.ascontiguousarray(codes, dtype=np.uint8).tobytes()
    p = st["predicate"]
    p["grid"].update(dims=dims, cells=list(codes.shape), total=int(codes.size), lo=lo, hi=hi)
    p["decisions"].update(
        data=base64.b64encode(zlib.compress(raw, 6)).decode(),
        sha256=hashlib.sha256(raw).hexdigest(),
    )
    p["leaking_regions"] = []
    p["witnesses"] = []
    n = np.bincount(codes.ravel(), minlength=5).tolist()
    p["counts"].update(
        outside=n[0],
        inside=n[1],
        certified=n[2],
        undecided=n[3],
        violation=n[4],
        boundary=n[2] + n[3] + n[4],
        uncertified=n[3] + n[4],
    )
    p["epsilon"]["per_class"] = []
    return st


def sphere_codes(n: int, d: int, leak_side: float = 0.5) -> Any:
    """A sphere of radius 0.6 in [−1, 1]^d: shell cells certified, leaking where x > leak_side."""
    import numpy as np

    c = (np.arange(n) + 0.5) / n * 2 - 1
    grids = np.meshgrid(*([c] * d), indexing="ij")
    r = np.sqrt(sum(g * g for g in grids))
    h = 2.0 / n
    codes = np.where(r < 0.6 - h, 1, 0).astype(np.uint8)
    shell = np.abs(r - 0.6) <= h
    codes[shell] = 2
    codes[shell & (grids[0] > leak_side)] = 3
    return codes
