"""Recorded transition datasets: drive a policy from grid starts, keep every 20 ms step.

The dataset is a :class:`~abfcert.schema.transitions.TransitionSet` over the path states
``(d_e, θ_e, v_x, v_y, r)`` with one episode id per record and the centre-line curvature at
the start of each step as the disturbance ``kappa``; the extra signals of each record
(curvature here and ahead, position along the track, the commands, damage, time) go to a
sidecar file ``<name>.extras.json`` in the same record order, named in ``source``.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from abfcert.schema.transitions import TransitionSet
from abfcert.torcs import protocol as P
from abfcert.torcs.bridge import Session, Timeouts
from abfcert.torcs.evaluate import policy_actor
from abfcert.torcs.observe import PATH_INDEX, PATH_STATES, commands
from abfcert.torcs.policy import MlpPolicy
from abfcert.torcs.race import Race, grid_starts

S = P.S
DT = 0.02
EXTRAS = (
    "kappa",
    "kappa_5",
    "kappa_10",
    "kappa_20",
    "kappa_40",
    "width",
    "dist_from_start",
    "steer_cmd",
    "accel_cmd",
    "brake_cmd",
    "damage",
    "sim_time",
    "gear",
)
"""Extra columns, taken from the *next* state's commands (those applied during the step)
and from the *current* state for everything else."""


def _extras(x: np.ndarray, y: np.ndarray) -> list[float]:
    cmds = {"steer_cmd", "accel_cmd", "brake_cmd"}
    return [float(y[S[n]] if n in cmds else x[S[n]]) for n in EXTRAS]


def record_grid(
    policy: MlpPolicy,
    *,
    track: str = "g-track-1",
    episodes: int = 16,
    max_steps: int = 2500,
    seed: int = 0,
    timeouts: Timeouts | None = None,
    say: Callable[[str], None] = print,
) -> tuple[TransitionSet, list[list[float]]]:
    """Episodes from grid positions spread over the lap (shuffled by ``seed``)."""
    actor = policy_actor(policy)
    rng = np.random.default_rng(seed)
    state: list[list[float]] = []
    kappa: list[list[float]] = []
    nxt: list[list[float]] = []
    episode: list[int] = []
    extras: list[list[float]] = []
    session: Session | None = None
    try:
        session = Session(Race(track=track), timeouts=timeouts)
        starts = list(grid_starts(float(session.state[S["track_length"]]), episodes))
        rng.shuffle(starts)
        for e, start in enumerate(starts):
            session.close()
            session = Session(Race(track=track, distance_to_start=start), timeouts=timeouts)
            x = session.state
            for _ in range(max_steps):
                y = session.step(*commands(actor(x)))
                state.append(x[PATH_INDEX].tolist())
                kappa.append([float(x[S["kappa"]])])
                nxt.append(y[PATH_INDEX].tolist())
                episode.append(e)
                extras.append(_extras(x, y))
                x = y
                if abs(x[S["d_e"]]) > x[S["width"]] / 2 or int(x[S["car_state"]]) & P.CAR_STATE_OUT:
                    break
            say(f"episode {e + 1}/{len(starts)} from {start:g} m: {len(state)} transitions so far")
    finally:
        if session is not None:
            session.close()
    ts = TransitionSet(
        system="torcs",
        source=(
            f"abfcert torcs record: TORCS {track}, grid starts, 20 ms lock step; extra "
            f"columns {','.join(EXTRAS)} in the .extras.json sidecar"
        ),
        states=list(PATH_STATES),
        dt=DT,
        state=state,
        next_state=nxt,
        episode=episode,
        disturbances=["kappa"],
        disturbance_values=kappa,
    )
    return ts, extras


def extras_path(path: Path) -> Path:
    return path.with_name(path.stem + ".extras.json")


def write(ts: TransitionSet, extras: list[list[float]], path: Path) -> Path:
    """Write the dataset and its sidecar; returns the sidecar's path."""
    path.write_text(ts.model_dump_json() + "\n")
    side = extras_path(path)
    side.write_text(json.dumps({"columns": list(EXTRAS), "values": extras}) + "\n")
    return side
