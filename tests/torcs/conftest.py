"""Fixtures for the TORCS tests.

Tests marked ``torcs`` need Debian's TORCS and our robot (``abfcert torcs setup``). On a
developer machine without them they are skipped with the reason; in CI (``CI`` set) a missing
installation is an error, since .ci/torcs-setup must have installed it. A session fixture
checks at the end that no TORCS process started by these tests is still running.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from abfcert.torcs.bridge import RUN_PREFIX
from abfcert.torcs.paths import find_system, layout


def torcs_processes() -> list[int]:
    """Live TORCS session processes that belong to no other running program: children of
    this process, or orphans (re-parented to init after their Python side died). A TORCS
    that another program (say, a training run) drives is not ours to judge."""
    found = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmd = (proc / "cmdline").read_bytes().split(b"\0")
            fields = (proc / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        state, ppid = fields[0], int(fields[1])
        ours = cmd and cmd[0].endswith(b"torcs-bin") and RUN_PREFIX.encode() in b" ".join(cmd)
        if ours and state not in ("Z", "X") and ppid in (1, os.getpid()):
            found.append(int(proc.name))
    return found


def torcs_missing_reason() -> str | None:
    if find_system() is None:
        return "TORCS is not installed (run `python -m abfcert.torcs setup`)"
    if not layout().robot_so.is_file():
        return "the abfcert robot is not built (run `python -m abfcert.torcs setup`)"
    return None


@pytest.fixture(scope="session", autouse=True)
def no_torcs_outlives_the_tests() -> Iterator[None]:
    before = set(torcs_processes())
    yield
    left = sorted(set(torcs_processes()) - before)
    for pid in left:
        with contextlib.suppress(OSError):
            os.kill(pid, 9)
    assert not left, f"TORCS processes outlived the tests: {left}"


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    reason = torcs_missing_reason()
    if reason is None or os.environ.get("CI"):
        return  # in CI the tests run and fail loudly: .ci/torcs-setup must have installed it
    for item in items:
        if item.get_closest_marker("torcs") is not None:
            item.add_marker(pytest.mark.skip(reason=reason))
