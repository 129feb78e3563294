"""2 ms transitions and offset bursts: offline parts, then against real TORCS."""

from __future__ import annotations

import itertools
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from abfcert.schema.transitions import QuerySet
from abfcert.torcs import protocol as P
from abfcert.torcs.bridge import Pose, Session
from abfcert.torcs.driver import answer_state, periods
from abfcert.torcs.observe import FINE_DT, FINE_INDEX, PATH_INDEX, PATH_STATES
from abfcert.torcs.perturbed import (
    NOISE,
    POLICY,
    PerturbConfig,
    Recording,
    _Offset,
    load,
    record_perturbed,
    save,
)
from abfcert.torcs.policy import MlpPolicy
from abfcert.torcs.policy import load as load_policy
from abfcert.torcs.race import Race

S = P.S
ROOT = Path(__file__).resolve().parents[2]


def shipped_policy() -> MlpPolicy:
    return load_policy(ROOT / "certificates/torcs/policy.json")


def test_one_physics_step_is_answered_from_one_period() -> None:
    assert periods(FINE_DT) == 1


def test_offset_moves_at_its_speed_then_holds() -> None:
    o = _Offset(-1.0, 2.0)  # 2 m/s: 4 cm per 20 ms step, 25 steps to reach -1 m
    got = [o.at(k) for k in range(40)]
    assert got[0] == pytest.approx(-0.04) and got[23] == pytest.approx(-0.96)
    assert all(g == -1.0 for g in got[24:])
    assert all(a >= b for a, b in itertools.pairwise(got))


def _recording(n: int = 6, fine: bool = True) -> Recording:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(n, 5))
    return Recording(
        x, rng.normal(size=(n, 3)), x + 0.1, np.zeros(n, np.int64), np.zeros(n, np.int8), n,
        [], x + 0.01 if fine else None,
    )  # fmt: skip


def test_fine_recording_swaps_the_successor_and_the_step(tmp_path: Path) -> None:
    rec = _recording()
    fine = rec.fine()
    assert fine.dt == FINE_DT and rec.dt == 0.02
    np.testing.assert_array_equal(fine.next_state, rec.fine_state)
    assert fine.transitions("t").dt == FINE_DT
    save(rec, str(tmp_path / "r.npz"))
    again = load(str(tmp_path / "r.npz"))
    assert again.fine_state is not None
    np.testing.assert_array_equal(again.fine_state, rec.fine_state)
    np.testing.assert_array_equal(again.select(np.array([1, 3])).fine_state, rec.fine_state[[1, 3]])


def test_a_recording_without_2ms_successors_refuses_fine(tmp_path: Path) -> None:
    rec = _recording(fine=False)
    save(rec, str(tmp_path / "r.npz"))  # saved as NaN: recorded before the robot had them
    for r in (rec, load(str(tmp_path / "r.npz"))):
        with pytest.raises(ValueError, match="no 2 ms successors"):
            r.fine()


@pytest.mark.torcs
def test_the_robot_reports_the_state_after_the_first_physics_step() -> None:
    with Session(Race()) as s:
        assert np.isnan(s.state[FINE_INDEX]).all()  # no period of ours yet
        xs, ys = [s.state], []
        for _ in range(200):
            ys.append(s.step(0.05, 0.6, 0.0))
            xs.append(ys[-1])
        x = s.place(Pose(300.0, 0.5, 0.05, 20.0, 0.1, 0.02))
        assert np.isnan(x[FINE_INDEX]).all()  # a reset: nothing since
        after = s.step(0.0, 0.3, 0.0)
    x0, y = np.array(xs[100:-1]), np.array(ys[100:])
    fine, coarse = y[:, FINE_INDEX], y[:, PATH_INDEX]
    assert np.isfinite(fine).all()
    # one physics step of ten: a tenth of the period's displacement, to first order
    move_fine = fine[:, :2] - x0[:, PATH_INDEX[:2]]
    move = coarse[:, :2] - x0[:, PATH_INDEX[:2]]
    np.testing.assert_allclose(move_fine, move / 10, atol=2e-3)
    # the kinematic row of d_e: ḋ_e = v_x sin θ_e + v_y cos θ_e at the step's start
    p = x0[:, PATH_INDEX]
    kin = p[:, 2] * np.sin(p[:, 1]) + p[:, 3] * np.cos(p[:, 1])
    np.testing.assert_allclose(move_fine[:, 0] / FINE_DT, kin, atol=0.05)
    assert np.isfinite(after[FINE_INDEX]).all()


@pytest.mark.torcs
def test_state_mode_answers_2ms_queries_from_the_first_physics_step() -> None:
    pts = [[0.5, 0.02, 19.0, 0.0, 0.0], [-1.0, -0.05, 21.0, 0.1, 0.02]]
    q = QuerySet(
        candidate_sha256="a" * 64, system="torcs", states=list(PATH_STATES), dt=FINE_DT,
        points=pts,
    )  # fmt: skip
    ts = answer_state(q, shipped_policy(), locations=2, say=lambda _: None)
    assert ts.dt == FINE_DT and ts.query == [0, 1] and "2 ms" in ts.source
    x, y = np.array(ts.state), np.array(ts.next_state)
    kin = x[:, 2] * np.sin(x[:, 1]) + x[:, 3] * np.cos(x[:, 1])
    np.testing.assert_allclose((y[:, 0] - x[:, 0]) / FINE_DT, kin, atol=0.05)


@pytest.mark.torcs
def test_offset_bursts_carry_the_car_off_the_centre_line() -> None:
    cfg = PerturbConfig(
        starts=1, steps=900, transient=250, burst=(200, 200), recover=200, kind="offset",
        offset_max=1.5, offset_speed=(1.0, 1.0), seed=3,
    )  # fmt: skip
    rec = record_perturbed(shipped_policy(), cfg, say=lambda _: None)
    assert rec.fine_state is not None and np.isfinite(rec.fine_state).all()
    noisy = rec.phase == NOISE
    assert noisy.any() and (rec.phase == POLICY).any()
    # the policy followed the shifted path: the car left the centre line during a burst
    first = np.flatnonzero(noisy)[:200]
    assert np.abs(rec.state[first[-1], 0]) > 0.3
    ou = record_perturbed(shipped_policy(), replace(cfg, kind="ou"), say=lambda _: None)
    assert not np.array_equal(ou.state[first], rec.state[first])


def test_a_car_that_stalls_in_its_start_is_lost() -> None:
    from abfcert.torcs.perturbed import _lost

    cfg = PerturbConfig(transient=500, min_speed=10.0)
    x = np.zeros(len(P.STATE_FIELDS))
    x[S["width"]], x[S["v_x"]] = 15.0, 4.0
    assert not _lost(x, cfg, 100, moving=False)  # still starting from rest
    assert _lost(x, cfg, 100, moving=True)  # had reached 10 m/s, now 4: stalled or spun
    assert _lost(x, cfg, 600, moving=False)  # after the transient, as before
    x[S["v_x"]] = 20.0
    assert not _lost(x, cfg, 100, moving=True)
