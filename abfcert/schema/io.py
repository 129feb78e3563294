"""Reading untrusted JSON files into models, with one-line errors that name the field."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from abfcert.errors import InputError

MAX_FILE_BYTES = 512 * 1024 * 1024

M = TypeVar("M", bound=BaseModel)


def _refuse_constant(name: str) -> Any:
    raise InputError(f"{name} is not allowed (numbers must be finite)")


def read_bytes(path: str | Path, *, what: str = "file", limit: int = MAX_FILE_BYTES) -> bytes:
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > limit:
            raise InputError(f"{what} {p} is {size:,} bytes (limit {limit:,})")
        with p.open("rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise InputError(f"cannot read {what} {p}: {exc.strerror or exc}") from None
    if len(data) > limit:
        raise InputError(f"{what} {p} exceeds {limit:,} bytes")
    return data


def parse_json(data: bytes, *, what: str = "file") -> Any:
    """Strict JSON: UTF-8, no NaN/Infinity, no duplicate keys, bounded nesting."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{what} is not UTF-8 text") from None

    def no_dupes(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in pairs:
            if k in out:
                raise InputError(f"{what} has a duplicate key {k!r}")
            out[k] = v
        return out

    try:
        return json.loads(text, parse_constant=_refuse_constant, object_pairs_hook=no_dupes)
    except InputError as exc:
        raise InputError(f"{what}: {exc.message}") from None
    except RecursionError:
        raise InputError(f"{what} is nested too deeply") from None
    except json.JSONDecodeError as exc:
        raise InputError(
            f"{what} is not valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno})"
        ) from None


def _path(loc: tuple[int | str, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def validate(model: type[M], obj: Any, *, what: str) -> M:
    """Validate ``obj`` against ``model``; the first error is reported with its field path."""
    try:
        return model.model_validate(obj)
    except ValidationError as exc:
        errs = exc.errors(include_url=False)
        # discriminated unions report the branch tag in the path: drop it
        e = errs[0]
        loc = tuple(p for p in e["loc"] if p not in ("mlp", "analytic"))
        msg = e["msg"].removeprefix("Value error, ")
        more = f" (and {len(errs) - 1} more)" if len(errs) > 1 else ""
        raise InputError(f"{msg}{more}", field=f"{what}.{_path(loc)}" if loc else what) from None


def sha256_hex(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()
