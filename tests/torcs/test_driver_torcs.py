"""Recording and answering queries against real TORCS."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from abfcert.schema.transitions import QuerySet, TransitionSet
from abfcert.torcs.driver import answer_file, answer_state
from abfcert.torcs.observe import OBSERVATION, PATH_STATES
from abfcert.torcs.policy import MlpPolicy
from abfcert.torcs.record import extras_path, record_grid, write

pytestmark = pytest.mark.torcs


def steady_policy() -> MlpPolicy:
    """A tiny hand-made MLP: steer = -0.5 tanh(d_e/2 + θ_e/0.2...), half throttle."""
    n = len(OBSERVATION)
    w1 = np.zeros((2, n))
    w1[0, 0], w1[0, 1] = -0.3, -0.6
    return MlpPolicy(
        sources=tuple(s for s, _, _ in OBSERVATION),
        offsets=np.array([o for _, o, _ in OBSERVATION]),
        scales=np.array([c for _, _, c in OBSERVATION]),
        weights=(w1,),
        biases=(np.array([0.0, 0.3]),),
        activations=("identity",),
        low=np.array([-1.0, -1.0]),
        high=np.array([1.0, 1.0]),
        controls=("steer", "accel"),
    )


def test_record_grid_makes_a_valid_dataset(tmp_path: Path) -> None:
    ts, extras = record_grid(steady_policy(), episodes=2, max_steps=150, say=lambda _: None)
    assert ts.states == list(PATH_STATES) and ts.dt == 0.02
    assert len(ts.state) == len(extras) == len(ts.episode or []) == 300
    x, y = np.array(ts.state), np.array(ts.next_state)
    assert np.array_equal(x[1:150], y[:149])  # consecutive records chain within an episode
    side = write(ts, extras, tmp_path / "t.json")
    assert side == extras_path(tmp_path / "t.json")
    again = TransitionSet.model_validate_json((tmp_path / "t.json").read_text())
    assert again == ts
    assert len(json.loads(side.read_text())["values"]) == 300


def test_state_mode_answers_exactly_at_the_queries(tmp_path: Path) -> None:
    pts = [[0.5, 0.02, 19.0, 0.0, 0.0], [-1.0, -0.05, 21.0, 0.1, 0.02], [0.0, 0.0, -3.0, 0.0, 0.0]]
    q = QuerySet(
        candidate_sha256="a" * 64, system="torcs", states=list(PATH_STATES), dt=0.04, points=pts
    )
    ts = answer_state(q, steady_policy(), locations=2, say=lambda _: None)
    assert ts.exact and ts.query == [0, 1]  # v_x < 0 cannot be placed: left unanswered
    assert np.allclose(ts.state, pts[:2], rtol=1e-5, atol=1e-4)
    moved = np.array(ts.next_state)[:, 0] - np.array(ts.state)[:, 0]
    assert np.all(np.abs(moved) < 0.1)  # 40 ms at ~20 m/s with small heading errors


def test_answer_file_grid_mode(tmp_path: Path) -> None:
    ts, extras = record_grid(steady_policy(), episodes=1, max_steps=100, say=lambda _: None)
    write(ts, extras, tmp_path / "rec.json")
    q = QuerySet(
        candidate_sha256="b" * 64,
        system="torcs",
        states=["d_e", "theta_e"],
        dt=0.02,
        points=[[0.0, 0.0], [0.1, 0.01]],
    )
    (tmp_path / "q.json").write_text(q.model_dump_json())
    (tmp_path / "p.json").write_text(json.dumps(steady_policy().to_json()))
    out = answer_file(
        tmp_path / "q.json", tmp_path / "p.json", mode="grid", recorded=tmp_path / "rec.json"
    )
    assert out.query == [0, 1] and not out.exact
    assert all(row in [r[:2] for r in ts.state] for row in out.state)


def test_state_mode_picks_places_with_the_queried_curvature() -> None:
    pts = [[0.0, 0.0, 20.0, 0.0, 0.0]] * 3
    q = QuerySet(
        candidate_sha256="d" * 64,
        system="torcs",
        states=list(PATH_STATES),
        dt=0.02,
        points=pts,
        disturbances=["kappa"],
        disturbance_values=[[0.0], [0.01], [-0.0165]],
    )
    ts = answer_state(q, steady_policy(), say=lambda _: None)
    assert ts.disturbances == ["kappa"] and ts.disturbance_values is not None
    got = [w[0] for w in ts.disturbance_values]
    assert got[0] == 0.0  # g-track-1 has straights
    assert abs(got[1] - 0.01) < 0.003 and got[2] < -0.01  # and curves both ways
