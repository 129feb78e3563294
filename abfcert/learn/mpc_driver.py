"""The driver of a candidate whose controller is the external ``mpc``: the MPC rebuilt from
the candidate's recorded parameters on the learner's instance of its built-in model, its
action at each query state and disturbance, held over the query's step (the equations
driver integrates). ``abfcert drive`` dispatches here for such candidates."""

from __future__ import annotations

import numpy as np

from abfcert.drivers.equations import Control
from abfcert.learn.evaluate import instance_of
from abfcert.learn.instance import KAPPA
from abfcert.learn.mpc import MPC  # noqa: F401  (its solver stack is the learn extra: import now)
from abfcert.learn.policy import external_controller
from abfcert.schema.candidate import Candidate


def mpc_control(c: Candidate) -> tuple[Control, str]:
    """``(control(x, w), description)`` for the driver: ``w``'s column κ is the curvature the
    MPC reads (the candidate's one disturbance)."""
    instance = instance_of(c)
    mpc = external_controller(c.controller.model_dump(), instance)
    col = [w.name for w in c.system.disturbances].index(KAPPA)

    def control(x: np.ndarray, w: np.ndarray) -> np.ndarray:
        return mpc(x, w[:, col])

    cfg = mpc.cfg
    return control, f"abfcert MPC (horizon {cfg.horizon} × {cfg.dt:g} s, OSQP on the condensed QP)"
