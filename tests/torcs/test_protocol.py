"""The Python wire format agrees with the robot's protocol.h, field by field."""

from __future__ import annotations

import re

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from abfcert.torcs import protocol as P
from abfcert.torcs.paths import robot_sources


def header_fields(macro: str) -> list[str]:
    src = robot_sources()
    assert src is not None
    text = (src / "protocol.h").read_text()
    body = re.search(rf"#define {macro}\(X\)(.*?)(?:\n\s*\n|\n/\*)", text, re.S)
    assert body, macro
    no_comments = re.sub(r"/\*.*?\*/", "", body.group(1), flags=re.S)
    return re.findall(r"X\((\w+)\)", no_comments)


def header_constant(name: str) -> int:
    src = robot_sources()
    assert src is not None
    m = re.search(rf"#define {name}\s+(0x[0-9a-fA-F]+|\d+)u?", (src / "protocol.h").read_text())
    assert m, name
    return int(m.group(1), 0)


def test_state_fields_match_the_header() -> None:
    assert tuple(header_fields("ABFT_STATE_FIELDS")) == P.STATE_FIELDS


def test_request_fields_match_the_header() -> None:
    assert tuple(header_fields("ABFT_REQUEST_FIELDS")) == P.REQUEST_FIELDS


def test_constants_match_the_header() -> None:
    assert header_constant("ABFT_MAGIC") == P.MAGIC
    assert header_constant("ABFT_VERSION") == P.VERSION
    assert header_constant("ABFT_SLOTS") == P.SLOTS
    for kind in P.Kind:
        assert header_constant(f"ABFT_KIND_{kind.name}") == kind.value


def _robot_message(kind: int, seq: int, token: int, values: np.ndarray) -> bytes:
    return P.HEADER.pack(P.MAGIC, P.VERSION, kind, seq, token) + values.astype("<f8").tobytes()


@given(st.integers(0, 2**32 - 1), st.integers(0, 2**31 - 1))
def test_unpack_round_trip(seq: int, token: int) -> None:
    values = np.arange(len(P.STATE_FIELDS), dtype=float) * 0.5
    got = P.unpack(_robot_message(P.Kind.STATE, seq, token, values), token)
    assert got is not None
    assert got[0] == P.Kind.STATE and got[1] == seq
    assert np.array_equal(got[2], values)


def test_foreign_and_malformed_datagrams_are_ignored() -> None:
    values = np.zeros(len(P.STATE_FIELDS))
    good = _robot_message(P.Kind.STATE, 1, 7, values)
    assert P.unpack(good, 7) is not None
    assert P.unpack(good, 8) is None  # another session's token
    assert P.unpack(good[:-8], 7) is None  # truncated
    assert P.unpack(b"x" * len(good), 7) is None  # garbage
    assert P.unpack(_robot_message(99, 1, 7, values), 7) is None  # unknown kind


def test_request_layout() -> None:
    q = np.zeros(len(P.REQUEST_FIELDS))
    q[P.R["steer"]] = -0.25
    data = P.pack_request(P.Kind.ACT, 5, 9, q)
    assert len(data) == P.REQUEST_BYTES
    magic, version, kind, seq, token = P.HEADER.unpack_from(data)
    assert (magic, version, kind, seq, token) == (P.MAGIC, P.VERSION, P.Kind.ACT, 5, 9)
    assert np.frombuffer(data, "<f8", offset=P.HEADER.size)[P.R["steer"]] == -0.25
