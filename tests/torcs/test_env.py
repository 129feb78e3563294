"""The gymnasium env on real TORCS: API conformance, both reset modes, termination."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from abfcert.torcs.bridge import Pose  # noqa: E402
from abfcert.torcs.env import ENV_ID, TorcsPathTrackingEnv  # noqa: E402

pytestmark = pytest.mark.torcs


@pytest.mark.parametrize("mode", ["grid", "state"])
def test_check_env(mode: str) -> None:
    env = TorcsPathTrackingEnv(reset_mode=mode)
    try:
        check_env(env, skip_render_check=True)
    finally:
        env.close()


def test_registered_id_makes_the_env() -> None:
    env = gym.make(ENV_ID, max_steps=5)
    try:
        obs, _ = env.reset(seed=0)
        assert obs.shape == env.observation_space.shape and obs.dtype == np.float32
        for _ in range(5):
            obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        assert truncated and not terminated and reward <= 0.0
    finally:
        env.close()


def test_grid_reset_repeats_bit_exactly() -> None:
    env = TorcsPathTrackingEnv(grid_starts=(150.0,))
    acts = np.random.default_rng(0).uniform(-1, 1, size=(150, 2)).astype(np.float32)
    try:
        runs = []
        for _ in range(2):
            obs, _ = env.reset(seed=1)
            trace = [obs] + [env.step(a)[0] for a in acts]
            runs.append(np.array(trace))
        assert np.array_equal(runs[0], runs[1])
        pid = env.session.pid if env.session else None
        env.reset(options={"start": 400.0})  # a new grid position relaunches TORCS
        assert env.session is not None and env.session.pid != pid
    finally:
        env.close()


def test_state_reset_places_the_requested_pose() -> None:
    env = TorcsPathTrackingEnv(reset_mode="state")
    try:
        _, info = env.reset(options={"pose": Pose(dist=900.0, d_e=-1.0, theta_e=0.1, v_x=21.0)})
        assert info["d_e"] == pytest.approx(-1.0, abs=1e-4)
        assert info["theta_e"] == pytest.approx(0.1, abs=1e-5)
        assert info["v_x"] == pytest.approx(21.0, abs=1e-5)
    finally:
        env.close()


def test_driving_off_the_track_terminates_with_the_crash_penalty() -> None:
    env = TorcsPathTrackingEnv(reset_mode="state")
    try:
        env.reset(options={"pose": Pose(dist=300.0, d_e=6.0, theta_e=0.6, v_x=20.0)})
        for _ in range(500):
            _, reward, terminated, _, info = env.step(np.array([1.0, 1.0], dtype=np.float32))
            if terminated:
                break
        assert terminated and info["termination"] == "off_track"
        assert reward == env.reward.crash
    finally:
        env.close()
