"""Where the barrier pipeline's data and transitions come from, when not from the equations.

The built-in instances simulate their own equations (:mod:`abfcert.learn.sampling`); a
black-box simulator (TORCS) supplies the same four things through a :class:`TransitionSource`:
the training set with its held-out and recorded full states, the successors of full states
the loop synthesizes (counterexamples relabelled safe), the trajectories drawn in the report,
and the answers to the sampled mode's queries — with the final estimate of the kept round.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

if TYPE_CHECKING:
    from abfcert.learn.adversarial import BarrierConfig
    from abfcert.learn.barrier import TrainingSet
    from abfcert.learn.instance import Instance

Box = tuple[tuple[float, ...], tuple[float, ...]]


class TransitionSource(Protocol):
    name: str

    def prepare(
        self, cfg: BarrierConfig, instance: Instance, rng: np.random.Generator
    ) -> tuple[TrainingSet, np.ndarray, dict[str, Any], np.ndarray]:
        """(training set, held-out full states, statistics, recorded full states)."""
        ...

    def successors(self, full: np.ndarray, over: Box | None) -> np.ndarray:
        """Observed successors of full states, shape (N, K, d) (``over``: a hidden box)."""
        ...

    def trajectories(self) -> list[dict[str, Any]]: ...

    def answer(self, candidate: bytes, queries: bytes) -> Any:
        """The sampled mode's queries answered (a TransitionSet)."""
        ...

    def final(self, candidate: bytes, workers: int) -> Any:
        """The sampled-mode estimate of the kept candidate (an abfcert.api.Certificate)."""
        ...
