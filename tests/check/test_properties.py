"""Property tests over random small MLP barriers and random dynamics."""

from __future__ import annotations

import numpy as np
from builders import custom_candidate, layer
from cases import run
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from property_tools import roots_in_certified_cells_are_sound, unsafe_points_negative


def random_candidate(seed: int) -> dict:  # type: ignore[type-arg]
    rng = np.random.default_rng(seed)
    width = int(rng.integers(3, 9))
    w1 = rng.normal(0, 1.5, (width, 2))
    b1 = rng.normal(0, 0.5, width)
    w2 = rng.normal(0, 1.0, (1, width))
    # a bump: B = c − Σ x² + small MLP, so {B ≥ 0} is bounded and roots exist
    coeff = [float(x) for x in rng.normal(0, 1, 4)]
    eq = {
        "x": f"{coeff[0]}*x + {coeff[1]}*y + 0.3*sin(y) + kappa",
        "y": f"{coeff[2]}*x + {coeff[3]}*y - 0.2*x*y",
    }
    act = ["tanh", "sigmoid", "softplus"][seed % 3]
    hidden = np.vstack([w1, np.eye(2)])
    bias = np.concatenate([b1, [0.0, 0.0]])
    out = np.concatenate([0.3 * w2[0], [-1.0, -1.0]])
    # the last two hidden units use the `square` activation only in a separate network, so
    # mix: B = MLP_act(x) with an extra quadratic well through large negative tanh outputs
    return custom_candidate(
        equations=eq,
        states=["x", "y"],
        barrier={
            "inputs": [{"source": "x"}, {"source": "y"}],
            "layers": [
                layer(hidden.tolist(), bias.tolist(), act),
                layer([out.tolist()], [float(rng.uniform(0.2, 0.8))], "identity"),
            ],
        },
        domain=([-2.0, -2.0], [2.0, 2.0]),
        cells=[24, 24],
        unsafe=[{"dims": ["x"], "lo": [1.8], "hi": [2.0]}],
        initial=[{"dims": ["x", "y"], "lo": [-0.05, -0.05], "hi": [0.05, 0.05]}],
        disturbances=[{"name": "kappa", "lo": -0.1, "hi": 0.1}],
    )


@settings(max_examples=12, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.integers(0, 10_000))
def test_roots_in_certified_cells_have_positive_lie_derivative(seed: int) -> None:
    res = run(random_candidate(seed), depth=1)
    assert roots_in_certified_cells_are_sound(res, seed=seed, segments=2000)
    if res.predicate.separation.unsafe[0].proved:
        assert unsafe_points_negative(res, seed=seed)


def test_monotonicity_plain_ibp_never_lowers_epsilon() -> None:
    from cases import kinematic_stanley, leaking_arc

    for c in (leaking_arc(2.0, 40), random_candidate(7), kinematic_stanley((16, 16, 6))):
        tight = run(c).predicate
        loose = run(c, tight=False).predicate
        assert loose.counts.uncertified >= tight.counts.uncertified
        assert loose.counts.certified_with_zero <= tight.counts.certified_with_zero
        if tight.epsilon.cells is not None and loose.epsilon.cells is not None:
            assert loose.epsilon.cells >= tight.epsilon.cells
