"""The query driver without TORCS: nearest-neighbour answers and the dt rule."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from abfcert.errors import InputError
from abfcert.schema.transitions import QuerySet, TransitionSet
from abfcert.torcs.driver import answer_grid, nearest, periods

SHA = "0" * 64


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000))
def test_nearest_matches_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    data = rng.normal(size=(300, 3))
    pts = rng.normal(size=(40, 3))
    scale = np.array([1.0, 0.2, 5.0])
    d = (((pts[:, None, :] - data[None]) / scale) ** 2).sum(axis=2)
    got = nearest(pts, data, scale)
    # Ties aside, the same index; in any case the same distance (to rounding).
    assert np.allclose(d[np.arange(40), got], d.min(axis=1), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize(("dt", "k"), [(0.02, 1), (0.04, 2), (0.1, 5)])
def test_periods(dt: float, k: int) -> None:
    assert periods(dt) == k


@pytest.mark.parametrize("dt", [0.01, 0.03, 0.0])
def test_dt_not_a_multiple_of_20ms_is_refused(dt: float) -> None:
    with pytest.raises(InputError):
        periods(dt)


def recorded() -> TransitionSet:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(200, 5))
    kappa = [[0.01 if i % 2 else 0.0] for i in range(200)]
    return TransitionSet(
        disturbances=["kappa"],
        disturbance_values=kappa,
        system="torcs",
        source="test",
        states=["d_e", "theta_e", "v_x", "v_y", "r"],
        dt=0.02,
        state=x.tolist(),
        next_state=(x + 0.01).tolist(),
        episode=[0] * 200,
    )


def test_grid_answers_are_nearest_recorded_transitions() -> None:
    rec = recorded()
    q = QuerySet(
        candidate_sha256=SHA,
        system="torcs",
        states=["theta_e", "d_e"],
        dt=0.02,
        points=[rec.state[5][1::-1], rec.state[77][1::-1]],
    )
    ts = answer_grid(q, rec)
    assert ts.exact is False and ts.query == [0, 1] and ts.states == ["theta_e", "d_e"]
    assert ts.state[0] == rec.state[5][1::-1] and ts.next_state[1] == rec.next_state[77][1::-1]


def test_grid_refuses_other_states_or_dt() -> None:
    rec = recorded()
    with pytest.raises(InputError):
        answer_grid(
            QuerySet(
                candidate_sha256=SHA, system="torcs", states=["speed"], dt=0.02, points=[[1.0]]
            ),
            rec,
        )
    with pytest.raises(InputError):
        answer_grid(
            QuerySet(candidate_sha256=SHA, system="torcs", states=["d_e"], dt=0.04, points=[[1.0]]),
            rec,
        )


def test_grid_matches_the_queried_curvature_too() -> None:
    rec = recorded()
    q = QuerySet(
        candidate_sha256=SHA,
        system="torcs",
        states=["d_e", "theta_e"],
        dt=0.02,
        points=[rec.state[4][:2], rec.state[4][:2]],
        disturbances=["kappa"],
        disturbance_values=[[0.0], [0.01]],
    )
    ts = answer_grid(q, rec)
    assert ts.disturbances == ["kappa"] and ts.disturbance_values is not None
    assert ts.state[0] == rec.state[4][:2]  # record 4 is on a straight: exact match
    assert ts.disturbance_values[1] == [0.01]  # the curve query gets a curved record
