"""Planted known-answer systems with leaks, built here as candidates (sample-and-hold loops).

``drift``: ẋ = 0.5 + w, w ∈ [−0.1, 0.1], ẏ = 0; B = 1 − x² − y². Along each row the state
moves right at a speed in [0.4, 0.6], so the exact first time a state at x touches a cell
to its right that starts at x_D is (x_D − x)/0.6 under the worst disturbance (w ≡ 0.1). The
right half of the circle leaks (L_f B = −2x(0.5 + w) < 0 there).

``leaky``: ẋ = −x + 1.5 + w1, ẏ = u + w2, u = clip(−2y, −1, 1) held for Δt, w ∈ [−0.3, 0.3]²;
B = 1 − x² − y². Everything drifts towards (1.5, 0), outside the disc, so every trajectory
eventually leaves through the leaking right part of the circle; the controller pulls y to 0.
"""

from __future__ import annotations

from typing import Any

from tests.builders import custom_candidate, quadratic_barrier

DISC = {
    "barrier": quadratic_barrier(["x", "y"]),
    "domain": ([-2.0, -2.0], [2.0, 2.0]),
    "unsafe": [{"dims": ["x"], "lo": [1.8], "hi": [2.0]}],
    "initial": [{"dims": ["x", "y"], "lo": [-0.2, -0.2], "hi": [0.2, 0.2]}],
}


def drift(dt: float = 0.05, cells: int = 40) -> dict[str, Any]:
    return custom_candidate(
        name="drift",
        equations={"x": "0.5 + w", "y": "0"},
        states=["x", "y"],
        cells=[cells, cells],
        disturbances=[{"name": "w", "lo": -0.1, "hi": 0.1}],
        loop={"kind": "zero_order_hold", "dt": dt},
        **DISC,
    )


def leaky(dt: float = 0.05, cells: int = 40) -> dict[str, Any]:
    return custom_candidate(
        name="leaky",
        equations={"x": "-x + 1.5 + w1", "y": "u + w2"},
        states=["x", "y"],
        cells=[cells, cells],
        laws={"u": "-2*y"},
        disturbances=[
            {"name": "w1", "lo": -0.3, "hi": 0.3},
            {"name": "w2", "lo": -0.3, "hi": 0.3},
        ],
        loop={"kind": "zero_order_hold", "dt": dt},
        **DISC,
    )
