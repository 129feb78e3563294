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


class _NonFinite:
    """Where JSON had ``NaN``, ``Infinity`` or ``-Infinity`` (located, then refused)."""

    def __init__(self, name: str) -> None:
        self.name = name


def _locate(obj: Any, path: str = "") -> tuple[str, str] | None:
    """The path and spelling of the first non-finite constant in ``obj`` (depth first)."""
    stack: list[tuple[Any, str]] = [(obj, path)]
    while stack:
        node, at = stack.pop()
        if isinstance(node, _NonFinite):
            return at, node.name
        if isinstance(node, dict):
            items = [(v, f"{at}.{k}" if at else str(k)) for k, v in node.items()]
        elif isinstance(node, list):
            items = [(v, f"{at}[{i}]") for i, v in enumerate(node)]
        else:
            continue
        stack.extend(reversed(items))
    return None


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
    """Strict JSON: UTF-8 (a leading byte-order mark is allowed), no NaN/Infinity (refused
    naming their field), no duplicate keys, bounded nesting."""
    try:
        text = data.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError:
        raise InputError(f"{what} is not UTF-8 text") from None
    seen: list[_NonFinite] = []

    def constant(name: str) -> _NonFinite:
        seen.append(_NonFinite(name))
        return seen[-1]

    def no_dupes(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in pairs:
            if k in out:
                raise InputError(f"{what} has a duplicate key {k!r}")
            out[k] = v
        return out

    try:
        obj = json.loads(text, parse_constant=constant, object_pairs_hook=no_dupes)
    except RecursionError:
        raise InputError(f"{what} is nested too deeply") from None
    except json.JSONDecodeError as exc:
        msg = exc.msg.removesuffix(" at")  # "Invalid control character at"
        raise InputError(
            f"{what} is not valid JSON ({msg} at line {exc.lineno} column {exc.colno})"
        ) from None
    if seen:
        found = _locate(obj)
        at, name = found if found is not None else ("", seen[0].name)
        raise InputError(
            f"{name} is not allowed (numbers must be finite)",
            field=f"{what}.{at}" if at else what,
        )
    return obj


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
        loc = tuple(p for p in e["loc"] if p not in ("mlp", "analytic", "external"))
        msg = e["msg"].removeprefix("Value error, ")
        more = f" (and {len(errs) - 1} more)" if len(errs) > 1 else ""
        raise InputError(f"{msg}{more}", field=f"{what}.{_path(loc)}" if loc else what) from None


def sha256_hex(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()
