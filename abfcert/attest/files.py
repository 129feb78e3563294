"""Writing a file so that readers see the old content or the new, never a torn one.

``write_atomic`` writes a temporary file in the target's directory (same file system, so the
final rename is atomic), flushes it to disk, then renames it over the target; on any error the
temporary file is removed and the target is untouched. With ``overwrite=False`` the rename is
a hard link, which fails instead of replacing an existing target, so two writers cannot both
believe they created the file.
"""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
from pathlib import Path

from abfcert.errors import InputError

_NO_LINKS = {errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.ENOSYS, errno.EXDEV}


def write_atomic(
    path: str | os.PathLike[str],
    data: bytes,
    *,
    mode: int | None = None,
    overwrite: bool = True,
) -> None:
    """Atomically make ``path`` contain exactly ``data``.

    ``mode`` sets the file's permission bits exactly (e.g. ``0o600`` for a private key);
    ``None`` gives a new file ``0o666`` less the umask, as ``open`` would. With
    ``overwrite=False`` an existing ``path`` is an :class:`InputError` and is left alone.
    Failures to write are :class:`InputError` naming the path.
    """
    target = Path(path)
    temp = target.with_name(f".{target.name}.{secrets.token_hex(8)}.tmp")
    try:
        _write_new(temp, data, mode)
    except OSError as exc:
        raise InputError(f"cannot write {target}: {exc.strerror or exc}") from exc
    try:
        _install(temp, target, overwrite)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            temp.unlink()
        if isinstance(exc, FileExistsError):
            raise InputError(f"refusing to overwrite existing file {target}") from exc
        if isinstance(exc, OSError):
            raise InputError(f"cannot write {target}: {exc.strerror or exc}") from exc
        raise
    _sync_directory(target.parent)


def _write_new(temp: Path, data: bytes, mode: int | None) -> None:
    """Create ``temp`` (which must not exist) holding ``data`` on disk; remove it on error."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    # Created owner-only and widened later if asked, so a private key is never readable by
    # others, not even for an instant.
    fd = os.open(temp, flags, 0o600 if mode is not None else 0o666)
    try:
        if mode is not None and hasattr(os, "fchmod"):
            os.fchmod(fd, mode)
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view) :]
        os.fsync(fd)
    except BaseException:
        os.close(fd)
        with contextlib.suppress(OSError):
            temp.unlink()
        raise
    os.close(fd)


def _install(temp: Path, target: Path, overwrite: bool) -> None:
    if overwrite:
        os.replace(temp, target)
        return
    try:
        os.link(temp, target)
    except OSError as exc:
        if isinstance(exc, FileExistsError) or exc.errno not in _NO_LINKS:
            raise
        # No hard links on this file system: check-then-rename leaves a tiny race window,
        # which is the best such a file system allows.
        if target.exists():
            raise FileExistsError(errno.EEXIST, "file exists", str(target)) from exc
        os.replace(temp, target)
        return
    with contextlib.suppress(OSError):
        temp.unlink()


def _sync_directory(directory: Path) -> None:
    # Makes the rename itself durable; not every platform can open a directory.
    with contextlib.suppress(OSError):
        fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
