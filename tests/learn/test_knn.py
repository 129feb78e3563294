"""kNN labelling on toy sets."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("sklearn")

from abfcert.learn.knn import relabel, sample_unsafe

pytestmark = pytest.mark.learn

LO, HI = np.zeros(2), np.ones(2)


def disc(rng: np.random.Generator, n: int, r: float = 0.2) -> np.ndarray:
    a = rng.uniform(0, 2 * np.pi, n)
    rad = r * np.sqrt(rng.uniform(0, 1, n))
    return 0.5 + np.stack([rad * np.cos(a), rad * np.sin(a)], axis=1)


def test_unsafe_samples_avoid_the_safe_cluster_and_fill_the_rest() -> None:
    rng = np.random.default_rng(0)
    safe = disc(rng, 2000)
    xu, rounds = sample_unsafe(rng, safe, LO, HI, 1500, m=500, k=10)
    assert xu.shape == (1500, 2) and rounds >= 3
    dist = np.linalg.norm(xu - 0.5, axis=1)
    assert np.all(dist > 0.17)  # none inside the safe disc (up to its fuzzy edge)
    area = 1 - np.pi * 0.2**2
    far = np.mean(dist > 0.3)
    assert far > 0.8 * (1 - np.pi * 0.3**2) / area  # spread over the remaining domain


def test_majority_rule_is_strict_and_uses_normalised_coordinates() -> None:
    safe = np.array([[0.0, 0.0], [0.0, 0.1], [0.1, 0.0]])
    unsafe = np.array([[1.0, 1.0], [1.0, 0.9], [0.9, 1.0]])
    q = np.array([[0.05, 0.05], [0.95, 0.95]])
    assert relabel(q, safe, unsafe, LO, HI, k=3).tolist() == [True, False]
    # exactly k/2 safe neighbours is not "more than k/2": unsafe
    q2 = np.array([[0.5, 0.5]])
    s2, u2 = np.array([[0.4, 0.5], [0.6, 0.5]]), np.array([[0.5, 0.4], [0.5, 0.6]])
    assert relabel(q2, s2, u2, LO, HI, k=4).tolist() == [False]
    # a wide dimension is shrunk to [0, 1] before distances are taken
    lo, hi = np.array([0.0, 0.0]), np.array([100.0, 1.0])
    s3 = np.array([[0.0, 0.5], [1.0, 0.5], [2.0, 0.5]])  # close in normalised x
    u3 = np.array([[50.0, 0.45], [50.0, 0.55], [50.0, 0.5]])
    assert relabel(np.array([[0.5, 0.9]]), s3, u3, lo, hi, k=3).tolist() == [True]
