"""The barrier pipeline for an external controller abfcert can run (``mpc``): the built-in
equations supply the data, as for any policy, but nothing of the controller can be bounded,
so every round's quick check and the final estimate are the sampled mode, its queries
answered by the equations driver with the controller's actions (the paper's method for a
controller seen only through its transitions)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from abfcert.learn.adversarial import (
    BarrierConfig,
    _trajectories,
    observed_successors,
    prepare_data,
)
from abfcert.learn.barrier import TrainingSet
from abfcert.learn.instance import Instance
from abfcert.learn.policy import controller
from abfcert.learn.quickcheck import sampled_check
from abfcert.learn.source import Box


@dataclass
class ControllerSource:
    """A :class:`abfcert.learn.source.TransitionSource` over the candidate's own equations,
    driven by the external controller of ``block``."""

    cfg: BarrierConfig
    instance: Instance
    block: dict[str, Any]
    substeps: int = 2
    policy: Any = field(init=False)

    def __post_init__(self) -> None:
        self.policy = controller(self.block, self.instance)

    @property
    def name(self) -> str:
        return f"equations driver, external controller {self.block['name']}"

    def prepare(
        self, cfg: BarrierConfig, instance: Instance, rng: np.random.Generator
    ) -> tuple[TrainingSet, np.ndarray, dict[str, Any], np.ndarray]:
        return prepare_data(cfg, instance, self.block, rng)

    def successors(self, full: np.ndarray, over: Box | None) -> np.ndarray:
        return observed_successors(self.instance, self.policy, full, over)

    def trajectories(self) -> list[dict[str, Any]]:
        return _trajectories(self.cfg, self.instance, self.policy, str(self.block["name"]))

    def answer(self, candidate: bytes, queries: bytes) -> Any:
        from abfcert.drivers.equations import answer
        from abfcert.learn.mpc_driver import mpc_control
        from abfcert.schema import load_candidate

        control, source = mpc_control(load_candidate(candidate))
        return answer(candidate, queries, substeps=self.substeps, control=control, source=source)

    def final(self, candidate: bytes, workers: int) -> Any:
        return sampled_check(candidate, workers, self.substeps, self.answer)
