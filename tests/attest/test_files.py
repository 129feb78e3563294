"""write_atomic: the target holds the old bytes or the new, never a torn or stray file."""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

import pytest

from abfcert.attest import write_atomic
from abfcert.errors import InputError


def _names(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir())


def test_writes_and_replaces(tmp_path: Path) -> None:
    target = tmp_path / "cert.json"
    write_atomic(target, b"one")
    assert target.read_bytes() == b"one"
    write_atomic(target, b"two" * 100_000)
    assert target.read_bytes() == b"two" * 100_000
    assert _names(tmp_path) == ["cert.json"]


def test_default_mode_follows_the_umask(tmp_path: Path) -> None:
    old = os.umask(0o027)
    try:
        write_atomic(tmp_path / "f", b"x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "f").stat().st_mode) == 0o640


@pytest.mark.parametrize("mode", [0o600, 0o644, 0o400])
def test_explicit_mode_is_exact(tmp_path: Path, mode: int) -> None:
    old = os.umask(0o077)
    try:
        write_atomic(tmp_path / "f", b"x", mode=mode)
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "f").stat().st_mode) == mode


def test_no_overwrite_refuses_and_keeps_the_old_file(tmp_path: Path) -> None:
    target = tmp_path / "f"
    target.write_bytes(b"old")
    with pytest.raises(InputError, match="refusing to overwrite"):
        write_atomic(target, b"new", overwrite=False)
    assert target.read_bytes() == b"old"
    assert _names(tmp_path) == ["f"]
    write_atomic(tmp_path / "g", b"new", overwrite=False)
    assert (tmp_path / "g").read_bytes() == b"new"


def test_no_overwrite_without_hard_links(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def no_link(src: object, dst: object) -> None:
        raise OSError(errno.EPERM, "links not supported")

    monkeypatch.setattr(os, "link", no_link)
    write_atomic(tmp_path / "f", b"a", overwrite=False)
    with pytest.raises(InputError, match="refusing to overwrite"):
        write_atomic(tmp_path / "f", b"b", overwrite=False)
    assert (tmp_path / "f").read_bytes() == b"a"
    assert _names(tmp_path) == ["f"]


@pytest.mark.parametrize("failing", ["fsync", "write", "replace"])
def test_failure_leaves_target_untouched_and_no_temp_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, failing: str
) -> None:
    target = tmp_path / "f"
    target.write_bytes(b"old")

    def boom(*args: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, failing, boom)
    with pytest.raises(InputError, match="No space left"):
        write_atomic(target, b"new")
    monkeypatch.undo()
    assert target.read_bytes() == b"old"
    assert _names(tmp_path) == ["f"]


def test_interrupt_propagates_and_cleans_up(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def interrupt(*args: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", interrupt)
    with pytest.raises(KeyboardInterrupt):
        write_atomic(tmp_path / "f", b"new")
    monkeypatch.undo()
    assert _names(tmp_path) == []


def test_missing_directory_is_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="cannot write"):
        write_atomic(tmp_path / "no" / "such" / "f", b"x")
