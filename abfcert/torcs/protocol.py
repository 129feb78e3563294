"""The lock-step wire format shared with the robot (``torcs-robot/protocol.h``).

A datagram is a 16-byte header ``(magic u32, version u16, kind u16, seq u32, token u32)``
followed by little-endian float64 values: :data:`STATE_FIELDS` from the robot,
:data:`REQUEST_FIELDS` to it. A test reads the header file and checks that both lists agree
with it field by field, so the C++ and Python sides cannot drift apart silently.
"""

from __future__ import annotations

import struct
from enum import IntEnum

import numpy as np

MAGIC = 0x54464241
VERSION = 2
HEADER = struct.Struct("<IHHII")

STATE_FIELDS: tuple[str, ...] = (
    "d_e", "theta_e", "v_x", "v_y", "r",
    "kappa", "kappa_5", "kappa_10", "kappa_20", "kappa_40",
    "width", "to_left", "to_right", "v_z", "accel_x", "accel_y",
    "damage", "dist_raced", "dist_from_start", "track_length",
    "sim_time", "substeps", "step", "laps", "car_state", "race_state",
    "engine_rpm", "gear", "steer_cmd", "accel_cmd", "brake_cmd",
    "pos_x", "pos_y", "pos_z", "yaw", "roll", "pitch", "seg_id",
    "spin_fr", "spin_fl", "spin_rr", "spin_rl",
    "steer_lock", "fuel", "cur_lap_time", "last_lap_time", "collision",
    "resets", "reset_ok", "speed",
    "d_e_fine", "theta_e_fine", "v_x_fine", "v_y_fine", "r_fine",
)  # fmt: skip

REQUEST_FIELDS: tuple[str, ...] = (
    "steer", "accel", "brake", "clutch", "gear", "auto_gear", "slot",
    "pose_dist", "pose_d_e", "pose_theta_e", "pose_v_x", "pose_v_y", "pose_r",
)  # fmt: skip

S = {name: i for i, name in enumerate(STATE_FIELDS)}
"""Index of each state field in a state vector."""

R = {name: i for i, name in enumerate(REQUEST_FIELDS)}
"""Index of each request field in a request vector."""

STATE_BYTES = HEADER.size + 8 * len(STATE_FIELDS)
REQUEST_BYTES = HEADER.size + 8 * len(REQUEST_FIELDS)

SLOTS = 8
"""Snapshot slots in the robot; slot 0 holds the settled start of the race."""


class Kind(IntEnum):
    """Message kinds (``header.kind``)."""

    STATE = 1
    ERROR = 2
    BYE = 3
    ACT = 10
    SAVE = 11
    RESTORE = 12
    PLACE = 13
    END = 14


ERROR_TEXT = {
    1: "malformed request",
    2: "in-process reset is disabled (the simulator's struct layout differs from the headers)",
    3: "no such snapshot slot, or the slot is empty",
    4: "pose refused (non-finite, v_x <= 0, |theta_e| > 1.5 rad or far off the track)",
}

# Race-engine bits (interfaces/car.h) that end an episode: the car is out of the race.
CAR_STATE_OUT = 0x000000FF | 0x00000200 | 0x00000400 | 0x00000800


def pack_request(kind: Kind, seq: int, token: int, values: np.ndarray) -> bytes:
    """One request datagram; ``values`` has ``len(REQUEST_FIELDS)`` float64 entries."""
    return HEADER.pack(MAGIC, VERSION, int(kind), seq, token) + values.astype("<f8").tobytes()


def unpack(data: bytes, token: int) -> tuple[Kind, int, np.ndarray] | None:
    """``(kind, seq, values)`` of a robot datagram, or None for anything not ours."""
    if len(data) != STATE_BYTES:
        return None
    magic, version, kind, seq, tok = HEADER.unpack_from(data)
    if magic != MAGIC or version != VERSION or tok != token:
        return None
    try:
        k = Kind(kind)
    except ValueError:
        return None
    return k, seq, np.frombuffer(data, dtype="<f8", offset=HEADER.size).copy()
