"""The a priori float32 error of a controller network: the float32 evaluation (three summation
orders: BLAS sgemm, an ascending and a descending loop) of 100,000 states — a third of them on a
first-layer ReLU kink — lies inside the exact network's rigorous float64 enclosure widened by
the bound; mpmath confirms the exact values on a subset; dropping the bound fails."""

from __future__ import annotations

import itertools

import mpmath
import numpy as np
import pytest

from abfcert.interval.float32 import Float32Network, output_error, representable, squash_error
from abfcert.interval.mlp import build_network, value_bounds

N_STATES = 100_000


def _net(
    seed: int, widths: tuple[int, ...] = (3, 128, 128, 2)
) -> list[tuple[np.ndarray, np.ndarray, str]]:
    rng = np.random.default_rng(seed)
    layers = []
    for k, (m, n) in enumerate(itertools.pairwise(widths)):
        w = (rng.normal(0, 1.5 / np.sqrt(m), (n, m))).astype(np.float32).astype(np.float64)
        b = rng.normal(0, 0.3, n).astype(np.float32).astype(np.float64)
        layers.append((w, b, "relu" if k < len(widths) - 2 else "identity"))
    return layers


def _states(layers: list[tuple[np.ndarray, np.ndarray, str]], seed: int) -> np.ndarray:
    """Random normalised inputs; every third is moved onto a first-layer unit's kink."""
    rng = np.random.default_rng(seed)
    z = rng.uniform(-3.0, 3.0, (N_STATES, 3))
    w, b, _ = layers[0]
    k = rng.integers(0, w.shape[0], N_STATES)
    on = np.arange(N_STATES) % 3 == 0
    wk = w[k[on]]
    z[on] -= ((z[on] * wk).sum(1) + b[k[on]])[:, None] * wk / (wk * wk).sum(1, keepdims=True)
    return z


def _float32(
    layers: list[tuple[np.ndarray, np.ndarray, str]], z: np.ndarray, order: str
) -> np.ndarray:
    h = z.astype(np.float32)
    for w, b, act in layers:
        w32, b32 = w.astype(np.float32), b.astype(np.float32)
        if order == "blas":
            a = h @ w32.T + b32
        else:
            cols = range(w32.shape[1]) if order == "up" else reversed(range(w32.shape[1]))
            a = np.broadcast_to(b32, (h.shape[0], w32.shape[0])).copy()
            for j in cols:  # one float32 rounding per term, in this order
                a = (a + h[:, j : j + 1] * w32[:, j]).astype(np.float32)
        h = np.maximum(a, np.float32(0)) if act == "relu" else a
    return h.astype(np.float64)


@pytest.mark.parametrize("seed", [0, 1])
def test_float32_evaluation_lies_in_the_widened_enclosure(seed: int) -> None:
    layers = _net(seed)
    net = build_network(layers)
    f32 = Float32Network.build(net)
    z = _states(layers, seed)
    y_lo, y_hi = value_bounds(net, z, z)  # rigorous enclosure of the exact network at z
    e = output_error(f32, z, z)
    # a priori (any summation order): n·u per layer, where sgemm's error is nearer √n·u
    assert np.isfinite(e).all() and (e < 1e-2).all()
    for order in ("blas", "up", "down"):
        y32 = _float32(layers, z, order)
        assert ((y_lo - e <= y32) & (y32 <= y_hi + e)).all(), order
    # the bound matters: float32 leaves the exact enclosure (this test can fail)
    y32 = _float32(layers, z, "blas")
    assert (~((y_lo <= y32) & (y32 <= y_hi))).mean() > 0.5
    # and it is not vacuous: within 1000× of the largest error seen
    assert e.max() < 1000 * np.abs(y32 - 0.5 * (y_lo + y_hi)).max()


def test_the_exact_enclosure_agrees_with_mpmath() -> None:
    layers = _net(3, (3, 16, 16, 2))
    net = build_network(layers)
    z = _states(layers, 3)[:200]
    y_lo, y_hi = value_bounds(net, z, z)
    mpmath.mp.prec = 200
    for i in range(z.shape[0]):
        h = [mpmath.mpf(float(v)) for v in z[i]]
        for w, b, act in layers:
            a = [
                sum(
                    (mpmath.mpf(float(w[r, c])) * h[c] for c in range(len(h))),
                    mpmath.mpf(float(b[r])),
                )
                for r in range(w.shape[0])
            ]
            h = [max(v, mpmath.mpf(0)) for v in a] if act == "relu" else a
        for j in range(2):
            assert y_lo[i, j] <= h[j] <= y_hi[i, j]


def test_squash_error_covers_sb3s_float32_rescale() -> None:
    rng = np.random.default_rng(5)
    low, high = np.array([-3.0, -0.5]), np.array([3.0, 0.5])
    y = rng.normal(0, 2, (N_STATES, 2))
    exact = low + (np.tanh(y) + 1.0) * (0.5 * (high - low))
    low32, high32 = low.astype(np.float32), high.astype(np.float32)
    t = np.tanh(y.astype(np.float32))
    sb3 = low32 + (np.float32(0.5) * (t + np.float32(1.0)) * (high32 - low32))
    err = np.abs(sb3.astype(np.float64) - exact)
    # the input's own rounding to float32 is part of e_y (the caller's output error)
    e_y = np.abs(y.astype(np.float32).astype(np.float64) - y)
    assert (err <= squash_error(e_y, low, high) * (1 + 1e-9)).all()


def test_binary32_representability() -> None:
    assert representable(np.array([0.5, 3.0, np.float32(0.1)]))
    assert not representable(np.array([0.1]))
    assert not representable(np.array([1e300]))
