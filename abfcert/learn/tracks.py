"""Random tracks: a piecewise-constant curvature profile κ(s) over arc length s.

Segments have random lengths in ``[seg_min, seg_max]`` metres; each is straight with
probability ``p_straight``, else an arc of curvature drawn uniformly from the candidate's κ
interval. Arrays, so many tracks can be looked up at once (vectorised rollouts).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Tracks:
    """``breaks[i]`` are the segment end points (m) of track i, ``kappa[i]`` the curvatures;
    beyond the last break the last curvature continues."""

    breaks: np.ndarray  # (N, K), increasing along axis 1
    kappa: np.ndarray  # (N, K)

    def at(self, s: np.ndarray) -> np.ndarray:
        """κ of every track at its own arc length ``s`` (shape (N,))."""
        k = np.minimum((self.breaks < s[:, None]).sum(axis=1), self.kappa.shape[1] - 1)
        return self.kappa[np.arange(s.size), k]  # type: ignore[no-any-return]

    def one(self, i: int) -> Tracks:
        return Tracks(self.breaks[i : i + 1], self.kappa[i : i + 1])


def random_tracks(
    rng: np.random.Generator,
    n: int,
    kappa: tuple[float, float],
    *,
    length: float = 3000.0,
    seg_min: float = 30.0,
    seg_max: float = 300.0,
    p_straight: float = 0.3,
) -> Tracks:
    """``n`` random tracks of at least ``length`` metres."""
    k = int(np.ceil(length / seg_min)) + 1
    seg = rng.uniform(seg_min, seg_max, size=(n, k))
    breaks = np.cumsum(seg, axis=1)
    curv = rng.uniform(kappa[0], kappa[1], size=(n, k))
    curv[rng.random((n, k)) < p_straight] = 0.0
    return Tracks(breaks, curv)


def arc_rate(
    d_e: np.ndarray,
    theta_e: np.ndarray,
    v: np.ndarray,
    kappa: np.ndarray,
    v_y: np.ndarray | None = None,
) -> np.ndarray:
    """The speed of the vehicle's projection on the path: ṡ = v cos θ_e / (1 − κ d_e)
    (kinematic), ṡ = (v_x cos θ_e − v_y sin θ_e) / (1 − κ d_e) with a lateral speed v_y."""
    if v_y is None:
        return v * np.cos(theta_e) / (1.0 - kappa * d_e)  # type: ignore[no-any-return]
    return (v * np.cos(theta_e) - v_y * np.sin(theta_e)) / (1.0 - kappa * d_e)  # type: ignore[no-any-return]
