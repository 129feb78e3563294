"""Real TORCS in lock step: timing, determinism, resets, failure handling, cleanup."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from abfcert.torcs import protocol as P
from abfcert.torcs.bridge import Pose, Session, Timeouts
from abfcert.torcs.errors import TorcsError
from abfcert.torcs.race import Race

pytestmark = pytest.mark.torcs
S = P.S
BOOKKEEPING = [S["resets"]]  # counts resets, so it differs after one by design


def actions(n: int, seed: int = 0) -> list[tuple[float, float, float]]:
    rng = np.random.default_rng(seed)
    return [(float(rng.uniform(-0.3, 0.3)), float(rng.uniform(0.0, 1.0)), 0.0) for _ in range(n)]


def drive(s: Session, acts: list[tuple[float, float, float]]) -> np.ndarray:
    return np.array([s.step(*a) for a in acts])


def physics(states: np.ndarray) -> np.ndarray:
    return np.delete(states, BOOKKEEPING, axis=1)


def gone(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return True
    return state in ("Z", "X")


def test_5000_lock_steps_of_exactly_20_ms() -> None:
    with Session() as s:
        first = s.state.copy()
        states = drive(s, [(0.0, 0.4, 0.0)] * 5000)
    sub = np.concatenate([[first[S["substeps"]]], states[:, S["substeps"]]])
    t = np.concatenate([[first[S["sim_time"]]], states[:, S["sim_time"]]])
    steps = np.concatenate([[first[S["step"]]], states[:, S["step"]]])
    assert np.all(np.diff(sub) == 10)  # ten 2 ms physics steps per control period, always
    assert np.all(np.diff(steps) == 1)
    assert np.max(np.abs(np.diff(t) - 0.02)) < 1e-9  # the engine's own clock agrees
    assert states[-1, S["dist_raced"]] > first[S["dist_raced"]] + 50  # the car did move


def test_restoring_the_start_equals_a_fresh_process() -> None:
    acts = actions(400)
    with Session() as a:
        fresh = drive(a, acts)
        a.restore(0)
        again = drive(a, acts)
    with Session() as b:
        other = drive(b, acts)
    assert np.array_equal(physics(fresh), physics(again))
    assert np.array_equal(fresh, other)


def test_mid_run_snapshot_restores_bit_exactly() -> None:
    with Session() as s:
        drive(s, actions(300, seed=1))
        s.save(3)
        acts = actions(300, seed=2)
        one = drive(s, acts)
        s.restore(3)
        two = drive(s, acts)
    assert np.array_equal(physics(one), physics(two))


def test_state_reset_is_deterministic_and_places_the_car() -> None:
    pose = Pose(dist=600.0, d_e=1.2, theta_e=-0.05, v_x=18.0, v_y=0.2, r=0.03)
    acts = actions(200, seed=3)
    with Session() as s:
        x = s.place(pose)
        one = drive(s, acts)
        y = s.place(pose)
        two = drive(s, acts)
    # equal_nan: right after a reset the 2 ms fields are NaN by design (no period since)
    assert np.array_equal(physics(x[None]), physics(y[None]), equal_nan=True)
    assert np.array_equal(physics(one), physics(two))
    got = [x[S[n]] for n in ("d_e", "theta_e", "v_x", "v_y", "r", "dist_from_start")]
    assert np.allclose(got, [1.2, -0.05, 18.0, 0.2, 0.03, 600.0], rtol=1e-5, atol=1e-4)


def test_refused_pose_is_a_clear_error() -> None:
    with Session() as s, pytest.raises(TorcsError, match="pose refused"):
        s.place(Pose(dist=10.0, d_e=0.0, theta_e=0.0, v_x=-1.0))
    with Session() as s:
        s.step(0.0, 0.1)  # the session is still usable after a refusal elsewhere


def test_two_sessions_run_side_by_side() -> None:
    with Session() as a, Session(Race(distance_to_start=300.0)) as b:
        assert a.pid != b.pid
        for _ in range(200):
            xa = a.step(0.0, 0.5)
            xb = b.step(0.0, 0.5)
        assert xa[S["step"]] == xb[S["step"]] == 200
        assert abs(xa[S["dist_from_start"]] - xb[S["dist_from_start"]]) > 100


def test_close_kills_nothing_else_and_removes_the_run_dir() -> None:
    s = Session()
    pid, run = s.pid, s.run_dir
    assert pid is not None and run.is_dir()
    s.close()
    s.close()  # twice is fine
    assert gone(pid) and not run.exists()
    with pytest.raises(TorcsError, match="closed"):
        s.step(0.0, 0.0)


def test_killing_torcs_gives_a_clear_error_not_a_hang() -> None:
    with Session() as s:
        s.step(0.0, 0.2)
        assert s.pid is not None
        os.kill(s.pid, signal.SIGKILL)
        t0 = time.monotonic()
        with pytest.raises(TorcsError, match="TORCS exited"):
            for _ in range(100):
                s.step(0.0, 0.2)
        assert time.monotonic() - t0 < 10


CHILD = """
import sys, time
from abfcert.torcs.bridge import Session
s = Session()
print(s.pid, s.run_dir, flush=True)
time.sleep(120)
"""


def test_killing_the_python_side_ends_torcs_within_seconds() -> None:
    child = subprocess.Popen([sys.executable, "-c", CHILD], stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout is not None
        pid_text, run = child.stdout.readline().split()
        pid = int(pid_text)
        assert not gone(pid)
        child.kill()
        child.wait(5)
        deadline = time.monotonic() + 5.0
        while not gone(pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert gone(pid), "TORCS outlived its Python parent"
    finally:
        if child.poll() is None:
            child.kill()
        shutil.rmtree(run, ignore_errors=True)


def test_a_silent_python_side_makes_the_robot_give_up() -> None:
    with Session(timeouts=Timeouts(robot=1.0)) as s:
        s.step(0.0, 0.0)
        time.sleep(2.0)
        with pytest.raises(TorcsError, match="exited"):
            s.step(0.0, 0.0)
