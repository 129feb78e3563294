"""kNN labelling (paper §IV-a) with a k-d tree (scikit-learn), in domain-normalised
coordinates (each dimension mapped to [0, 1], so metres, radians and m/s weigh alike).

Unsafe sampling: each round draws ``M`` uniform candidates ``X_c``; a candidate is dropped
when more than ``k/2`` of its ``k`` nearest neighbours in ``X_s ∪ X_u ∪ X_c`` (itself
excluded) are safe; the survivors join ``X_u``; repeat until ``N_u``.
Relabelling (adversarial loop): a counterexample is safe when more than ``k/2`` of its
``k`` nearest neighbours in ``X_s ∪ X_u`` are safe.
"""

from __future__ import annotations

import numpy as np


def _normalise(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return (x - lo) / (hi - lo)  # type: ignore[no-any-return]


def _safe_votes(
    points: np.ndarray, is_safe: np.ndarray, queries: np.ndarray, k: int, skip_self: bool
) -> np.ndarray:
    from sklearn.neighbors import NearestNeighbors

    nn = NearestNeighbors(n_neighbors=k + int(skip_self), algorithm="kd_tree").fit(points)
    _, idx = nn.kneighbors(queries)
    if skip_self:
        idx = idx[:, 1:]
    return is_safe[idx].sum(axis=1)  # type: ignore[no-any-return]


def sample_unsafe(
    rng: np.random.Generator,
    safe: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    n_unsafe: int,
    *,
    m: int = 4000,
    k: int = 10,
    max_rounds: int = 1000,
) -> tuple[np.ndarray, int]:
    """The paper's unsafe sampling; returns ``X_u`` (exactly ``n_unsafe`` rows) and the
    number of rounds."""
    s = _normalise(safe, lo, hi)
    unsafe = np.empty((0, lo.size))
    for r in range(1, max_rounds + 1):
        cand = rng.uniform(0.0, 1.0, size=(m, lo.size))
        pts = np.concatenate([s, unsafe, cand])
        is_safe = np.zeros(pts.shape[0], dtype=bool)
        is_safe[: s.shape[0]] = True
        votes = _safe_votes(pts, is_safe, cand, k, skip_self=True)
        unsafe = np.concatenate([unsafe, cand[votes <= k / 2]])
        if unsafe.shape[0] >= n_unsafe:
            return lo + unsafe[:n_unsafe] * (hi - lo), r
    raise RuntimeError(
        f"kNN sampling produced only {unsafe.shape[0]} unsafe states in {max_rounds} rounds"
    )


def relabel(
    points: np.ndarray,
    safe: np.ndarray,
    unsafe: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    *,
    k: int = 10,
) -> np.ndarray:
    """Whether each point is safe by the majority of its ``k`` nearest labelled neighbours."""
    if points.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    labelled = np.concatenate([safe, unsafe])
    is_safe = np.zeros(labelled.shape[0], dtype=bool)
    is_safe[: safe.shape[0]] = True
    votes = _safe_votes(
        _normalise(labelled, lo, hi), is_safe, _normalise(points, lo, hi), k, skip_self=False
    )
    return votes > k / 2  # type: ignore[no-any-return]
