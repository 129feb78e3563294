"""Known-answer systems with analytic barriers, as candidates (shared by tests and mutations)."""

from __future__ import annotations

import math
from typing import Any

from builders import custom_candidate, layer, quadratic_barrier, stable_linear_2d, to_bytes

from abfcert.check.run import CheckResult, check_candidate
from abfcert.check.settings import Settings


def run(c: dict[str, Any], **kw: Any) -> CheckResult:
    kw.setdefault("workers", 1)
    return check_candidate(to_bytes(c), Settings(**kw))


def stable() -> dict[str, Any]:
    return stable_linear_2d(40)


def rotation() -> dict[str, Any]:
    """ẋ = −y, ẏ = x: L_f B ≡ 0 on every circle (first layer rotated so floats do not cancel)."""
    return custom_candidate(
        equations={"x": "-y", "y": "x"},
        states=["x", "y"],
        barrier=quadratic_barrier(["x", "y"], rotation=0.3),
        domain=([-2.0, -2.0], [2.0, 2.0]),
        cells=[40, 40],
        unsafe=[{"dims": ["x"], "lo": [1.5], "hi": [2.0]}],
        initial=[{"dims": ["x", "y"], "lo": [-0.2, -0.2], "hi": [0.2, 0.2]}],
    )


def leaking_arc(k: float = 2.0, cells: int = 80) -> dict[str, Any]:
    """ẋ = −x + k, ẏ = −y, B = 1 − x² − y²: L_f B = 2 − 2kx on the circle; it leaks where
    x > 1/k (for k = 2 the arc |φ| < π/3, a third of the circle)."""
    return custom_candidate(
        equations={"x": f"-x + {k}", "y": "-y"},
        states=["x", "y"],
        barrier=quadratic_barrier(["x", "y"]),
        domain=([-2.0, -2.0], [2.0, 2.0]),
        cells=[cells, cells],
        unsafe=[{"dims": ["x"], "lo": [1.5], "hi": [2.0]}],
        initial=[{"dims": ["x", "y"], "lo": [-0.2, -0.2], "hi": [0.2, 0.2]}],
    )


def hidden_case(h_rate: str = "-h") -> dict[str, Any]:
    """Observed x, hidden h ∈ H = [−1, 1]: ẋ = −x + 0.1h; B = 1 − x² over x only.
    With ḣ = −h the hidden flow points into H; with ḣ = −h + 2 it leaves at h = 1."""
    return custom_candidate(
        equations={"x": "-x + 0.1*h", "h": h_rate},
        states=["x", "h"],
        dims=["x"],
        barrier={
            "inputs": [{"source": "x"}],
            "layers": [layer([[1.0]], [0.0], "square"), layer([[-1.0]], [1.0], "identity")],
        },
        domain=([-2.0], [2.0]),
        cells=[63],
        unsafe=[{"dims": ["x"], "lo": [1.5], "hi": [2.0]}],
        initial=[{"dims": ["x"], "lo": [-0.2], "hi": [0.2]}],
        hidden={"dims": ["h"], "lo": [-1.0], "hi": [1.0]},
    )


def partial_observation(invariant: bool = True, cells: int = 40) -> dict[str, Any]:
    """Path tracking's shape in miniature: observed (x, y), hidden (w, r) ∈ H = [−1, 1]²
    feeding the observed flow, the observed errors feeding the hidden flow back.

    ẋ = −x + 0.1w, ẏ = −y + 0.1r; B = 1 − x² − y² over (x, y) only. On B = 0,
    L_f B = 2(x² + y²) − 0.2(xw + yr) ≥ 2 − 0.2√2 > 0 for every h ∈ H: a barrier.
    Invariant H: ẇ = −2w + 0.5x, ṙ = −2r + 0.5y; on a face (w = ±1) ẇ = ∓2 + 0.5x points in
    wherever |x| < 4 (all of D). Not invariant: ẇ = −w + 0.5x + 0.8r; on w = 1 it is
    −1 + 0.5x + 0.8r = 0.3 > 0 at x = 1, r = 1, a point of {B ≥ 0} × H: the flow truly leaves
    H — but only where the *other* hidden state r > 0.59 (with r at H's centre it points in)."""
    hidden_rates = (
        {"w": "-2*w + 0.5*x", "r": "-2*r + 0.5*y"}
        if invariant
        else {"w": "-w + 0.5*x + 0.8*r", "r": "-2*r + 0.5*y"}
    )
    return custom_candidate(
        equations={"x": "-x + 0.1*w", "y": "-y + 0.1*r", **hidden_rates},
        states=["x", "y", "w", "r"],
        dims=["x", "y"],
        barrier=quadratic_barrier(["x", "y"]),
        domain=([-2.0, -2.0], [2.0, 2.0]),
        cells=[cells, cells],
        unsafe=[{"dims": ["x"], "lo": [1.5], "hi": [2.0]}],
        initial=[{"dims": ["x", "y"], "lo": [-0.2, -0.2], "hi": [0.2, 0.2]}],
        hidden={"dims": ["w", "r"], "lo": [-1.0, -1.0], "hi": [1.0, 1.0]},
        samples={
            "full_states": {
                "dims": ["x", "y", "w", "r"],
                "points": [[1.0, 0.0, 0.5, 0.0], [0.0, -1.0, 0.0, 1.5]],
            }
        },
    )


def open_safe_set() -> dict[str, Any]:
    """B = 1 − x² does not depend on y: {B ≥ 0} reaches y = ±2, the domain boundary."""
    return custom_candidate(
        equations={"x": "-x", "y": "-y"},
        states=["x", "y"],
        barrier={
            "inputs": [{"source": "x"}, {"source": "y"}],
            "layers": [layer([[1.0, 0.0]], [0.0], "square"), layer([[-1.0]], [1.0], "identity")],
        },
        domain=([-2.0, -2.0], [2.0, 2.0]),
        cells=[32, 32],
        unsafe=[{"dims": ["x"], "lo": [1.5], "hi": [2.0]}],
        initial=[{"dims": ["x", "y"], "lo": [-0.2, -0.2], "hi": [0.2, 0.2]}],
    )


def controller_reads_hidden() -> dict[str, Any]:
    """ẋ = u, u = −x + 2h with hidden h ∈ [−1, 1] (ḣ = −h): at x = 1, L_f B = 2 − 4h < 0 for
    h > 1/2. Dropping h from the controller's bound (h = 0) would certify everything."""
    return custom_candidate(
        equations={"x": "u", "h": "-h"},
        states=["x", "h"],
        dims=["x"],
        controls=[{"name": "u", "lo": -10.0, "hi": 10.0}],
        laws={"u": "-x + 2*h"},
        barrier={
            "inputs": [{"source": "x"}],
            "layers": [layer([[1.0]], [0.0], "square"), layer([[-1.0]], [1.0], "identity")],
        },
        domain=([-2.0], [2.0]),
        cells=[63],
        unsafe=[{"dims": ["x"], "lo": [1.5], "hi": [2.0]}],
        initial=[{"dims": ["x"], "lo": [-0.2], "hi": [0.2]}],
        hidden={"dims": ["h"], "lo": [-1.0], "hi": [1.0]},
    )


def kinematic_stanley(cells: tuple[int, int, int] = (24, 24, 8)) -> dict[str, Any]:
    """The kinematic bicycle with a Stanley-like law and an ellipsoidal barrier."""
    from abfcert.systems.models import get_model

    m = get_model("kinematic_bicycle")
    r = (2.0, 0.5, 5.0)
    w1 = [[1.0 / r[0], 0, 0], [0, 1.0 / r[1], 0], [0, 0, 1.0 / r[2]]]
    return {
        "schema_version": "abfcert/candidate/v1",
        "name": "kinematic-stanley",
        "system": {
            "model": "kinematic_bicycle",
            "states": list(m.states),
            "controls": [
                {"name": "a", "lo": -3.0, "hi": 3.0},
                {"name": "delta", "lo": -0.5, "hi": 0.5},
            ],
            "disturbances": [{"name": "kappa", "lo": -0.01, "hi": 0.01}],
            "parameters": dict(m.parameters),
            "equations": dict(m.equations),
        },
        "controller": {
            "kind": "analytic",
            "name": "stanley",
            "laws": {"delta": "-theta_e - atan(k*d_e/v)", "a": "-0.5*(v - 30)"},
            "parameters": {"k": 1.0},
        },
        "barrier": {
            "inputs": [{"source": "d_e"}, {"source": "theta_e"}, {"source": "v", "offset": 30.0}],
            "layers": [
                layer(w1, [0.0, 0.0, 0.0], "square"),
                layer([[-1.0, -1.0, -1.0]], [1.0], "identity"),
            ],
        },
        "domain": {
            "dims": ["d_e", "theta_e", "v"],
            "lo": [-3.0, -1.0, 24.0],
            "hi": [3.0, 1.0, 36.0],
        },
        "grid": {"cells": list(cells)},
        "unsafe": [
            {"dims": ["d_e"], "lo": [2.5], "hi": [3.0]},
            {"dims": ["d_e"], "lo": [-3.0], "hi": [-2.5]},
        ],
        "initial": [
            {"dims": ["d_e", "theta_e", "v"], "lo": [-0.5, -0.1, 29.0], "hi": [0.5, 0.1, 31.0]}
        ],
    }


def arc_cell_share(k: float, cells: int) -> tuple[float, float]:
    """Analytic reference for ``leaking_arc``: the arc-length share of the leak and the share of
    circle-crossing cells that meet the leaking arc (dense sampling of the circle)."""
    n = 200_000
    h = 4.0 / cells
    leak_cells, all_cells = set(), set()
    for i in range(n):
        phi = 2 * math.pi * i / n
        x, y = math.cos(phi), math.sin(phi)
        c = (int((x + 2) / h), int((y + 2) / h))
        all_cells.add(c)
        if x > 1 / k:
            leak_cells.add(c)
    arc = 2 * math.acos(1 / k) / (2 * math.pi)
    return arc, len(leak_cells) / len(all_cells)


def disturbed_linear() -> dict[str, Any]:
    """ẋ = −x + w1, ẏ = −y + w2, w ∈ [−1, 1]²; B = 1 − x² − y²: L_f B = 2 − 2(x w1 + y w2)
    is negative for some w wherever |x| + |y| > 1 on the circle (it leaks on four arcs).
    Here ∂B/∂x and ∂B/∂y have opposite signs while f straddles 0: the case a corner-sum dot
    product gets wrong."""
    return custom_candidate(
        equations={"x": "-x + w1", "y": "-y + w2"},
        states=["x", "y"],
        barrier=quadratic_barrier(["x", "y"]),
        domain=([-2.0, -2.0], [2.0, 2.0]),
        cells=[40, 40],
        unsafe=[{"dims": ["x"], "lo": [1.5], "hi": [2.0]}],
        initial=[{"dims": ["x", "y"], "lo": [-0.2, -0.2], "hi": [0.2, 0.2]}],
        disturbances=[{"name": "w1", "lo": -1.0, "hi": 1.0}, {"name": "w2", "lo": -1.0, "hi": 1.0}],
    )


def ball(n: int, cells: int, k: float | None = None, half: float = 1.5) -> dict[str, Any]:
    """n-D ball: ẋ_i = −x_i (plus k on ẋ_0), B = 1 − |x|² on [−half, half]^n.

    L_f B = 2|x|² − 2k x_0, which on the sphere is 2 − 2k x_0: with k = None a barrier (every
    zero certifies), with k > 1 it leaks exactly on the cap x_0 > 1/k (:func:`cap_share`)."""
    st = [f"x{i}" for i in range(n)]
    eq = {s: f"-{s}" for s in st}
    if k is not None:
        eq["x0"] = f"-x0 + {k}"
    return custom_candidate(
        equations=eq,
        states=st,
        barrier=quadratic_barrier(st),
        domain=([-half] * n, [half] * n),
        cells=[cells] * n,
        unsafe=[{"dims": ["x0"], "lo": [0.9 * half], "hi": [half]}],
        initial=[{"dims": st, "lo": [-0.2] * n, "hi": [0.2] * n}],
    )


def cap_share(n: int, t: float) -> float:
    """The share of the unit sphere S^{n−1} ⊂ R^n where x_0 > t (−1 ≤ t ≤ 1). x_0 has the
    density ∝ (1 − s²)^{(n−3)/2} on [−1, 1]: for n = 3 the share is (1 − t)/2 (Archimedes),
    for n = 4 (acos t − t√(1 − t²))/π, for n = 5 ((1 − t) − (1 − t³)/3)/(4/3)."""
    if n == 3:
        return (1.0 - t) / 2.0
    if n == 4:
        return (math.acos(t) - t * math.sqrt(1.0 - t * t)) / math.pi
    if n == 5:
        return ((1.0 - t) - (1.0 - t**3) / 3.0) / (4.0 / 3.0)
    raise ValueError(f"no closed form here for n = {n}")
