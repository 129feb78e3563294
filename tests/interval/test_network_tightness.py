"""Tightness regression for the network bounds, so a change that silently loosens them is
noticed (soundness is tested elsewhere; this only compares widths).

Cells are the checker's reference grid cells in network coordinates (150 × 75 × 66 cells over
[−1, 1]³: half-widths 1/150, 1/75, 1/66); the barrier is 3 → 256 tanh → 1 with first-layer
weights N(0, 2²), the controller 3 → 128 → 128 → 2 ReLU (first layer N(0, 2²), then Kaiming).
Each ratio is (bound width) / (range of the true function over a 9³ lattice of the cell, in
float64, an inner estimate), averaged over cells and components. Measured when written
(3 seeds): Taylor gradient 1.34–1.38, Taylor mean-value value 1.10–1.17, cheap mean-value
value 1.67–2.13, IBP value 11–20, CROWN controller 1.05–1.10.
"""

from __future__ import annotations

import numpy as np
import pytest

from abfcert.interval import crown, mlp, taylor

from .samples import F64

HALF_WIDTHS = np.array([1 / 150, 1 / 75, 1 / 66])
N_CELLS = 48
LATTICE = 9


def _cells(rng: np.random.Generator) -> tuple[F64, F64]:
    c = rng.uniform(-1.0 + HALF_WIDTHS, 1.0 - HALF_WIDTHS, (N_CELLS, 3))
    return c - HALF_WIDTHS, c + HALF_WIDTHS


def _lattice(lo: F64, hi: F64) -> F64:
    """Shape (N_CELLS · LATTICE³, 3): a regular lattice in every cell, corners included."""
    g = np.linspace(0.0, 1.0, LATTICE)
    u = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    return (lo[:, None, :] + u[None] * (hi - lo)[:, None, :]).reshape(-1, 3)


def _sampled_range(values: F64) -> F64:
    """(N_CELLS, …) max − min over each cell's lattice points."""
    v = values.reshape(N_CELLS, LATTICE**3, -1)
    return v.max(axis=1) - v.min(axis=1)  # type: ignore[no-any-return]


def _ratio(lo: F64, hi: F64, sampled: F64) -> float:
    return float(np.mean((hi - lo).reshape(sampled.shape) / sampled))


def _barrier(seed: int) -> mlp.Network:
    rng = np.random.default_rng(seed)
    w1, b1 = rng.normal(0.0, 2.0, (256, 3)), rng.normal(0.0, 1.0, 256)
    w2 = rng.normal(0.0, 1.0 / 16.0, (1, 256))
    return mlp.build_network([(w1, b1, "tanh"), (w2, np.zeros(1), "identity")])


def _barrier_gradient(net: mlp.Network, x: F64) -> F64:
    """Float ``∇B(x) = Σ_j W2_j (1 − tanh² z_j) W1_j`` (one hidden layer), rows of x."""
    l1, l2 = net.layers
    t = np.tanh(x @ l1.weight.T + l1.bias)
    return ((1.0 - t * t) * l2.weight[0]) @ l1.weight  # type: ignore[no-any-return]


def _controller(seed: int) -> mlp.Network:
    rng = np.random.default_rng(seed)
    kaiming = np.sqrt(2.0 / 128)
    return mlp.build_network(
        [
            (rng.normal(0.0, 2.0, (128, 3)), rng.normal(0.0, 0.1, 128), "relu"),
            (rng.normal(0.0, kaiming, (128, 128)), rng.normal(0.0, 0.1, 128), "relu"),
            (rng.normal(0.0, kaiming, (2, 128)), np.zeros(2), "identity"),
        ]
    )


@pytest.fixture(scope="module")
def barrier_ratios() -> dict[str, float]:
    net = _barrier(0)
    model = taylor.TaylorModel.build(net)
    lo, hi = _cells(np.random.default_rng(100))
    pts = _lattice(lo, hi)
    grad_range = _sampled_range(_barrier_gradient(net, pts))
    value_range = _sampled_range(mlp.forward_point(net, pts))
    v_lo, v_hi, g_lo, g_hi = taylor.value_and_gradient_bounds(model, lo, hi)
    m_lo, m_hi = taylor.value_bounds_mean_value(model, lo, hi)
    i_lo, i_hi = mlp.value_bounds(net, lo, hi)
    return {
        "taylor_gradient": _ratio(g_lo, g_hi, grad_range),
        "taylor_value": _ratio(v_lo, v_hi, value_range),
        "mean_value": _ratio(m_lo, m_hi, value_range),
        "ibp_value": _ratio(i_lo, i_hi, value_range),
    }


def test_taylor_gradient_is_tight(barrier_ratios: dict[str, float]) -> None:
    assert barrier_ratios["taylor_gradient"] < 2.0, barrier_ratios


def test_taylor_mean_value_value_is_tight(barrier_ratios: dict[str, float]) -> None:
    assert barrier_ratios["taylor_value"] < 1.6, barrier_ratios


def test_cheap_mean_value_value_is_tight(barrier_ratios: dict[str, float]) -> None:
    """The IBP-gradient mean-value form is looser than the Taylor one but far tighter than
    IBP (measured 1.67–2.13 against IBP's 11–20)."""
    assert barrier_ratios["mean_value"] < 2.6, barrier_ratios
    assert barrier_ratios["mean_value"] < barrier_ratios["ibp_value"] / 4, barrier_ratios


def test_crown_controller_is_tight() -> None:
    net = _controller(1)
    lo, hi = _cells(np.random.default_rng(101))
    sampled = _sampled_range(mlp.forward_point(net, _lattice(lo, hi)))
    c_lo, c_hi = crown.output_bounds(crown.CrownModel.build(net), lo, hi)
    assert _ratio(c_lo, c_hi, sampled) < 1.5
