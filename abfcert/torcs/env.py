"""``abfcert/TorcsPathTracking-v0``: real TORCS as a black-box gymnasium environment.

Observation: :data:`abfcert.torcs.observe.OBSERVATION` (path-error state plus curvature here
and ahead, normalised), float32. Action: ``(steer, accel)`` in [-1, 1]² (accel < 0 brakes;
gears shift automatically). One step is one 20 ms control period of TORCS.

Reset modes:

- ``grid`` (the paper's setting): the car starts at rest on the centre line at one of the
  grid positions ``grid_starts`` (TORCS's "distance to start", metres before the start line);
  a new position relaunches TORCS, the same one restores the settled start in process, which
  is bit-identical to a relaunch.
- ``state`` (beyond the paper): the car is placed at an arbitrary pose, drawn at random or
  given as ``options={"pose": Pose(...)}``.

Episodes end when the car leaves the track (``|d_e|`` beyond half the width), turns around
(``|θ_e| > π/2``) or is out of the race; they are truncated after ``max_steps``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from abfcert.torcs import protocol as P
from abfcert.torcs.bridge import Pose, Session, Timeouts
from abfcert.torcs.errors import TorcsError
from abfcert.torcs.observe import OBS_NAMES, Reward, commands, observe
from abfcert.torcs.race import Race

ENV_ID = "abfcert/TorcsPathTracking-v0"
S = P.S


def _info(state: np.ndarray) -> dict[str, Any]:
    keys = (
        "d_e",
        "theta_e",
        "v_x",
        "v_y",
        "r",
        "kappa",
        "damage",
        "dist_raced",
        "dist_from_start",
        "laps",
        "sim_time",
        "step",
        "width",
    )
    return {k: float(state[S[k]]) for k in keys}


class TorcsPathTrackingEnv(gym.Env[np.ndarray, np.ndarray]):
    """Path tracking at a target speed on a real TORCS track."""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(
        self,
        track: str = "g-track-1",
        *,
        reset_mode: str = "grid",
        grid_starts: Sequence[float] | None = None,
        max_steps: int = 3000,
        reward: Reward | None = None,
        car: str = "car1-trb1",
        pose_low: Sequence[float] = (-2.0, -0.2, 15.0, -0.5, -0.2),
        pose_high: Sequence[float] = (2.0, 0.2, 25.0, 0.5, 0.2),
        timeouts: Timeouts | None = None,
    ) -> None:
        if reset_mode not in ("grid", "state"):
            raise ValueError("reset_mode must be 'grid' or 'state'")
        self.track = track
        self.car = car
        self.reset_mode = reset_mode
        self.grid_starts = tuple(grid_starts) if grid_starts else None
        self.max_steps = int(max_steps)
        self.reward = reward or Reward()
        self.pose_low = np.asarray(pose_low, dtype=np.float64)
        self.pose_high = np.asarray(pose_high, dtype=np.float64)
        self.timeouts = timeouts
        n = len(OBS_NAMES)
        # Finite bounds far beyond anything physical (checkers warn about infinite ones).
        self.observation_space = gym.spaces.Box(-1e3, 1e3, (n,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._session: Session | None = None
        self._start: float | None = None
        self._state = np.zeros(len(P.STATE_FIELDS))
        self._previous = np.zeros(2)
        self._steps = 0

    # -- sessions --------------------------------------------------------------------

    @property
    def session(self) -> Session | None:
        """The running TORCS session (None before the first reset or after close)."""
        return self._session

    def _launch(self, start: float) -> np.ndarray:
        self._close_session()
        race = Race(track=self.track, car=self.car, distance_to_start=start)
        self._session = Session(race, timeouts=self.timeouts)
        self._start = start
        return self._session.state

    def _close_session(self) -> None:
        if self._session is not None:
            self._session.close()
            self._session = None
            self._start = None

    def _grid_start(self) -> float:
        if self.grid_starts:
            return float(self.np_random.choice(np.asarray(self.grid_starts)))
        return 100.0

    def _reset_grid(self, start: float) -> np.ndarray:
        s = self._session
        if s is not None and s.alive and self._start == start and s.reset_supported:
            try:
                return s.restore(0)
            except TorcsError:
                pass  # fall back to a relaunch
        return self._launch(start)

    def _reset_state(self, pose: Pose | None) -> np.ndarray:
        if self._session is None or not self._session.alive:
            self._launch(self._grid_start())
        s = self._session
        assert s is not None
        if not s.reset_supported:
            raise TorcsError("reset_mode 'state' needs in-process reset, which is disabled here")
        if pose is None:
            length = float(s.state[S["track_length"]])
            x = self.np_random.uniform(self.pose_low, self.pose_high)
            dist = float(self.np_random.uniform(0.0, length))
            pose = Pose(dist, float(x[0]), float(x[1]), float(x[2]), float(x[3]), float(x[4]))
        return s.place(pose)

    # -- gymnasium API ---------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = options or {}
        if self.reset_mode == "grid":
            start = options.get("start")
            self._state = self._reset_grid(
                float(start) if start is not None else self._grid_start()
            )
        else:
            self._state = self._reset_state(options.get("pose"))
        self._previous = np.zeros(2)
        self._steps = 0
        return observe(self._state).astype(np.float32), _info(self._state)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._session is None:
            raise TorcsError("call reset() before step()")
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        x = self._session.step(*commands(a))
        self._state = x
        self._steps += 1
        off_track = abs(x[S["d_e"]]) > x[S["width"]] / 2.0
        turned = abs(x[S["theta_e"]]) > np.pi / 2.0
        out = (int(x[S["car_state"]]) & P.CAR_STATE_OUT) != 0
        terminated = bool(off_track or turned or out)
        reward = self.reward.crash if terminated else self.reward.step(x, a, self._previous)
        self._previous = a
        truncated = not terminated and self._steps >= self.max_steps
        info = _info(x)
        if terminated:
            info["termination"] = "off_track" if off_track else ("turned" if turned else "out")
        return observe(x).astype(np.float32), float(reward), terminated, truncated, info

    @property
    def raw_state(self) -> np.ndarray:
        """The last robot state vector (all fields of :data:`protocol.STATE_FIELDS`)."""
        return self._state

    def close(self) -> None:
        self._close_session()
        super().close()


def register() -> None:
    """Register :data:`ENV_ID` with gymnasium (idempotent)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="abfcert.torcs.env:TorcsPathTrackingEnv")


register()
