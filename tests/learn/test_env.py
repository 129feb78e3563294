"""The kinematic environment: gymnasium's checker, the model's equations, termination, reward."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

gym = pytest.importorskip("gymnasium")

from abfcert.learn.dynamics import rk4_scalar, scalar_rhs  # noqa: E402
from abfcert.learn.env import ENV_ID, KinematicPathTrackingEnv, Reward  # noqa: E402
from abfcert.learn.instance import KINEMATIC  # noqa: E402
from abfcert.systems.simulate import rhs, rk4_step  # noqa: E402

pytestmark = pytest.mark.learn


@pytest.mark.filterwarnings("ignore:.*symmetric and normalized space")
def test_env_passes_gymnasium_checker() -> None:
    from gymnasium.utils.env_checker import check_env

    env = gym.make(ENV_ID)
    check_env(env.unwrapped, skip_render_check=True)


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-2.9, 2.9),
    st.floats(-0.99, 0.99),
    st.floats(24.1, 35.9),
    st.floats(-3, 3),
    st.floats(-0.5, 0.5),
    st.floats(-0.01, 0.01),
)
def test_scalar_rhs_is_the_models_equations(
    d: float, th: float, v: float, a: float, dl: float, k: float
) -> None:
    m = KINEMATIC.model()
    x, u, w = [d, th, v], [a, dl], [k]
    fast = scalar_rhs(m)(x, u, w)
    ref = rhs(m)(np.array([x]), np.array([u]), np.array([w]))[0]
    assert np.allclose(fast, ref, rtol=1e-13, atol=1e-13)
    step = rk4_scalar(scalar_rhs(m), x, u, w, 0.01)
    ref_step = rk4_step(rhs(m), np.array([x]), np.array([u]), np.array([w]), 0.01)[0]
    assert np.allclose(step, ref_step, rtol=1e-13, atol=1e-13)


def test_step_is_one_rk4_step_with_clipped_action_and_held_curvature() -> None:
    env = KinematicPathTrackingEnv()
    obs, info = env.reset(seed=1, options={"state": [0.5, 0.1, 31.0], "kappa": 0.004})
    assert np.allclose(obs, [0.5, 0.1, 1.0], atol=1e-6) and info["kappa"] == 0.004
    obs, _, term, trunc, info = env.step(
        np.array([9.0, -2.0], dtype=np.float32)
    )  # clipped to (3, −0.5)
    ref = rk4_step(
        rhs(KINEMATIC.model()),
        np.array([[0.5, 0.1, 31.0]]),
        np.array([[3.0, -0.5]]),
        np.array([[0.004]]),
        0.01,
    )[0]
    assert np.array_equal(info["state"], ref)
    assert np.allclose(obs, [ref[0], ref[1], ref[2] - 30.0], atol=1e-6)
    assert not term and not trunc


def test_terminates_off_the_road_with_a_crash_penalty() -> None:
    env = KinematicPathTrackingEnv()
    env.reset(seed=0, options={"state": [2.49, 0.5, 30.0], "kappa": 0.0})
    _, r, term, _, info = env.step(np.array([0.0, 0.0], dtype=np.float32))
    assert term and info["state"][0] >= 2.5
    assert r < -Reward().crash + 1.0


def test_rate_penalty_and_truncation() -> None:
    env = KinematicPathTrackingEnv(max_steps=3)
    env.reset(seed=0, options={"state": [0.0, 0.0, 30.0], "kappa": 0.0})
    _, r1, *_ = env.step(np.array([0.0, 0.0], dtype=np.float32))
    _, r2, *_ = env.step(np.array([0.0, 0.4], dtype=np.float32))
    assert r1 == pytest.approx(1.0, abs=1e-6)
    assert r2 < r1 - Reward().w_rate * 0.4 + 0.05  # |Δδ| / 1 rad weighs w_rate
    _, _, term, trunc, _ = env.step(np.array([0.0, 0.4], dtype=np.float32))
    assert trunc and not term


def test_random_tracks_stay_in_the_curvature_interval() -> None:
    env = KinematicPathTrackingEnv()
    env.reset(seed=3)
    ks = []
    for _ in range(300):
        *_, info = env.step(np.zeros(2, dtype=np.float32))
        ks.append(info["kappa"])
    assert min(ks) >= KINEMATIC.kappa[0] and max(ks) <= KINEMATIC.kappa[1]
