"""Safe-state sampling: rollouts that never fail, thinned to an even cover."""

from __future__ import annotations

import numpy as np
import pytest

from abfcert.learn.instance import KINEMATIC
from abfcert.learn.policy import controller, speed_cap_signs
from abfcert.learn.rollouts import rollout
from abfcert.learn.sampling import SafeConfig, safe_states, successors, thin_uniform

from .helpers import linear_controller

pytestmark = pytest.mark.learn


def test_thinning_caps_every_bin_and_keeps_sparse_points() -> None:
    rng = np.random.default_rng(0)
    dense = rng.normal(0.0, 0.01, size=(20000, 3))
    sparse = rng.uniform(-1, 1, size=(300, 3))
    lo, hi = np.full(3, -1.0), np.ones(3)
    t = thin_uniform(rng, np.concatenate([dense, sparse]), lo, hi, 10, 3)
    k = np.clip(((t - lo) / (hi - lo) * 10).astype(int), 0, 9)
    _, counts = np.unique(k, axis=0, return_counts=True)
    assert counts.max() <= 3
    assert (np.abs(t) < 0.05).all(axis=1).sum() <= 8 * 3  # the dense blob is cut to its bins
    assert t.shape[0] > 200  # the sparse layer survives


def test_safe_states_come_from_rollouts_that_never_fail() -> None:
    rng = np.random.default_rng(1)
    pol = controller(linear_controller())
    cfg = SafeConfig(
        n_safe=500, trajectories=80, steps=150, init_low=(-2.4, -0.4, 26), init_high=(2.4, 0.4, 34)
    )
    x, stats = safe_states(rng, KINEMATIC, pol, cfg)
    assert x.shape == (500, 3) and stats["failed_rollouts"] > 0  # some rollouts fail ...
    assert np.all(np.abs(x[:, 0]) < KINEMATIC.unsafe_d)  # ... and none of their states is used
    succ = successors(KINEMATIC, pol, x[:10])
    assert succ.shape == (10, 2, 3)
    r = rollout(KINEMATIC, pol, x[:10], 1, kappa=lambda s, t: np.full(10, KINEMATIC.kappa[1]))
    assert np.allclose(r.states[1], succ[:, 1])


def test_speed_cap_signs() -> None:
    good = speed_cap_signs(linear_controller(k_v=0.5))
    assert good["accel_positive_at_v_min"] == 1.0 and good["accel_negative_at_v_max"] == 1.0
    bad = speed_cap_signs(linear_controller(k_v=-0.5))  # accelerates away from 30 m/s
    assert bad["accel_positive_at_v_min"] == 0.0 and bad["accel_negative_at_v_max"] == 0.0


def test_barrier_stage_refuses_a_policy_that_cannot_close_in_v(tmp_path: object) -> None:
    from dataclasses import replace
    from pathlib import Path

    pytest.importorskip("torch")
    from abfcert.errors import InputError
    from abfcert.learn import presets
    from abfcert.learn.adversarial import run_barrier
    from abfcert.learn.runfolder import RunFolder

    pre = presets.toy()
    with pytest.raises(InputError, match="speed-cap"):
        run_barrier(
            replace(pre.barrier, speed_check=True),
            linear_controller(k_v=-0.5),
            RunFolder(Path(str(tmp_path)) / "r"),
            instance=pre.instance,
            show_progress=False,
        )


def test_skip_leaves_out_the_start_of_every_rollout() -> None:
    """With ``skip`` no state of a rollout's first steps is kept: the initial states (drawn
    in a box, not reached) are not among them, the later ones are."""
    pol = controller(linear_controller())
    cfg = SafeConfig(
        n_safe=10**6,
        trajectories=20,
        steps=40,
        stride=1,
        per_bin=10**6,
        init_low=(-0.5, -0.1, 29),
        init_high=(0.5, 0.1, 31),
    )
    x0 = np.random.default_rng(3).uniform(cfg.init_low, cfg.init_high, size=(20, 3))
    every, _ = safe_states(np.random.default_rng(3), KINEMATIC, pol, cfg)
    later, _ = safe_states(np.random.default_rng(3), KINEMATIC, pol, cfg, skip=10)

    def has(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return (np.abs(a[:, None, :] - b[None, :, :]).max(axis=2) == 0).any(axis=1)

    assert has(x0, every).all() and not has(x0, later).any()
    assert later.shape[0] == 20 * 31 and every.shape[0] == 20 * 41
