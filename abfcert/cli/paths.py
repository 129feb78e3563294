"""Output paths, checked before any work starts: a long check must not end in "cannot write"
(or, worse, overwrite one of its own inputs)."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from abfcert.errors import InputError


def _same(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and a.samefile(b))
    except OSError:
        return False


def output_path(
    path: str | Path,
    *,
    what: str,
    option: str,
    inputs: Iterable[str | Path | None] = (),
    others: Iterable[str | Path | None] = (),
) -> Path:
    """``path`` as a file this command may write: not a directory, in a directory that exists
    and is writable, and neither one of the command's ``inputs`` nor one of its ``others``
    outputs. Refused with one line naming the option otherwise."""
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{p} is a directory; give a file name for the {what}", field=option)
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"the directory {parent} of the {what} does not exist", field=option)
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"the directory {parent} of the {what} is not writable", field=option)
    if p.exists() and not os.access(p, os.W_OK):
        raise InputError(f"{p} exists and is not writable", field=option)
    for q in inputs:
        if q is not None and _same(p, Path(q)):
            raise InputError(f"the {what} would overwrite the input {q}", field=option)
    for q in others:
        if q is not None and _same(p, Path(q)):
            raise InputError(f"the {what} and another output are the same file {q}", field=option)
    return p
