"""Nearest-neighbour synthesis of full states from observations (paper §IV-c).

A barrier over the observed dimensions o needs transitions at observations no rollout
visited. From the recorded full states (the observation set O_t with their hidden parts), an
observation o_b gets the hidden components of its nearest recorded observation
``o_nn = argmin_{o ∈ O_t} ‖o − o_b‖₂`` — distances in domain-normalised coordinates, the
metric the checker's sampled mode uses — and keeps its own observed components: the
synthesized full state, from which the system is simulated. With every state observed it is
the identity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abfcert.learn.instance import Instance


@dataclass(frozen=True)
class Synthesizer:
    """Recorded full states of one instance, indexed by their observations."""

    instance: Instance
    recorded: np.ndarray  # (M, n) full states

    def _normalise(self, obs: np.ndarray) -> np.ndarray:
        inst = self.instance
        return (obs - inst.lo) / (inst.hi - inst.lo)  # type: ignore[no-any-return]

    def nearest(self, obs: np.ndarray) -> np.ndarray:
        """Index of the recorded state whose observation is nearest to each row of ``obs``."""
        from sklearn.neighbors import NearestNeighbors

        inst = self.instance
        nn = NearestNeighbors(n_neighbors=1, algorithm="kd_tree")
        nn.fit(self._normalise(inst.observe(self.recorded)))
        _, idx = nn.kneighbors(self._normalise(obs))
        return idx[:, 0]  # type: ignore[no-any-return]

    def full(self, obs: np.ndarray) -> np.ndarray:
        """Synthesized full states: the observed columns from ``obs``, the hidden ones from
        the nearest recorded state."""
        inst = self.instance
        if not inst.hidden:
            return obs
        if obs.shape[0] == 0:
            return np.empty((0, inst.n_states))
        out = self.recorded[self.nearest(obs)].copy()
        out[:, list(inst.obs_columns)] = obs
        return out  # type: ignore[no-any-return]
