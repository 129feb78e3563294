"""Observation, commands and reward: the pieces every TORCS component shares."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from abfcert.torcs.observe import OBS_NAMES, Reward, commands, observe, signals
from abfcert.torcs.protocol import STATE_FIELDS, S


def state_with(**values: float) -> np.ndarray:
    x = np.zeros(len(STATE_FIELDS))
    for k, v in values.items():
        x[S[k]] = v
    return x


def test_observation_reads_the_named_signals() -> None:
    x = state_with(d_e=1.0, theta_e=0.1, v_x=25.0, kappa_10=0.01)
    assert list(signals(x)) == [x[S[n]] for n in OBS_NAMES]
    obs = dict(zip(OBS_NAMES, observe(x), strict=True))
    assert obs["d_e"] == 0.5 and obs["theta_e"] == 0.5 and obs["v_x"] == 1.0
    assert obs["kappa_10"] == 0.5 and obs["r"] == 0.0


@given(st.floats(-5, 5), st.floats(-5, 5))
def test_commands_split_accel_into_throttle_and_brake(steer: float, accel: float) -> None:
    s, throttle, brake = commands(np.array([steer, accel]))
    assert -1 <= s <= 1 and 0 <= throttle <= 1 and 0 <= brake <= 1
    assert throttle == 0 or brake == 0


@given(
    arrays(np.float64, 5, elements=st.floats(-50, 50)),
    arrays(np.float64, 2, elements=st.floats(-1, 1)),
    arrays(np.float64, 2, elements=st.floats(-1, 1)),
)
def test_reward_is_bounded_and_crashing_never_pays(
    path: np.ndarray, a: np.ndarray, prev: np.ndarray
) -> None:
    rw = Reward()
    x = state_with(d_e=path[0], theta_e=path[1] / 10, v_x=path[2])
    r = rw.step(x, a, prev)
    assert -1.0 <= r <= 0.0
    # Ending now costs at least as much as the worst possible discounted future.
    assert rw.crash <= sum(-1.0 * rw.gamma**k for k in range(5000))


def test_perfect_tracking_costs_nothing() -> None:
    a = np.array([0.1, 0.2])
    assert Reward().step(state_with(v_x=20.0), a, a) == 0.0
