"""RFC 8785 canonical JSON (the JSON Canonicalization Scheme, JCS).

``canonicalize(v)`` is the one byte string JCS assigns to the JSON value ``v``: UTF-8, no
insignificant whitespace, object members sorted by the UTF-16 code units of their names,
strings with only the mandatory escapes, numbers in ECMAScript's shortest round-trip form (so
every float64 reads back as the same float64; ``1.0`` is written ``1``). Two values have the
same canonical bytes exactly when they are the same JSON value, which is what lets a
signature cover a value rather than one of its many spellings.

JSON numbers are IEEE float64 values (RFC 8785 §3.2.2.3), so ``parse_json`` reads an integer
literal beyond ±(2^53 − 1) as the float it denotes: a float such as 2^53 is written as digits
without a fraction, and must read back as the same number for canonical bytes to re-canonicalize
to themselves.

Values outside the I-JSON data model are refused with :class:`InputError`: NaN and ±Inf,
integers outside ±(2^53 − 1) (a float64 reader would change them), non-string object keys,
and any Python type other than ``None``, ``bool``, ``int``, ``float``, ``str``, ``list`` /
``tuple`` and ``Mapping``. Subclasses of the scalar types are reduced to the base value, so an
overridden ``__str__`` or ``__float__`` cannot change what is signed.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any, TypeAlias

import rfc8785

from abfcert.errors import InputError

JsonValue: TypeAlias = bool | int | float | str | list["JsonValue"] | dict[str, "JsonValue"] | None
"""A value of the JSON data model, as plain Python built-ins."""

MAX_DEPTH = 128
"""Deepest nesting accepted; far beyond any abfcert document, far below the recursion limit."""

_INT_LIMIT = 2**53 - 1


def canonicalize(obj: object) -> bytes:
    """Return the RFC 8785 canonical bytes of ``obj``; :class:`InputError` if it is not JSON."""
    value = to_json_value(obj)
    try:
        return rfc8785.dumps(value)
    except rfc8785.CanonicalizationError as exc:
        raise InputError(f"cannot canonicalize: {exc}") from exc


def to_json_value(obj: object, path: str = "$", depth: int = 0) -> JsonValue:
    """Copy ``obj`` into plain built-in JSON types, refusing anything JCS cannot represent.

    ``path`` names the position in error messages (``$.predicate.cells[3]``).
    """
    if depth > MAX_DEPTH:
        raise InputError(f"{path}: nested deeper than {MAX_DEPTH} levels")
    if obj is None:
        return None
    if isinstance(obj, bool):
        return bool(obj)
    if isinstance(obj, int):
        return _integer(obj, path)
    if isinstance(obj, float):
        return _number(obj, path)
    if isinstance(obj, str):
        return str.__str__(obj)
    if isinstance(obj, Mapping):
        return _object(obj, path, depth)
    if isinstance(obj, list | tuple):
        return [to_json_value(v, f"{path}[{i}]", depth + 1) for i, v in enumerate(obj)]
    raise InputError(f"{path}: a {type(obj).__name__} is not a JSON value")


def _integer(obj: int, path: str) -> int:
    value = int.__index__(obj)
    if not -_INT_LIMIT <= value <= _INT_LIMIT:
        raise InputError(f"{path}: integer {value} is outside ±(2^53 − 1), JSON's exact range")
    return value


def _number(obj: float, path: str) -> float:
    value = float.__float__(obj)
    if not math.isfinite(value):
        raise InputError(f"{path}: {value} is not a JSON number (NaN and Inf are refused)")
    return value


def _object(obj: Mapping[object, object], path: str, depth: int) -> dict[str, JsonValue]:
    out: dict[str, JsonValue] = {}
    for key, value in obj.items():
        if not isinstance(key, str):
            raise InputError(f"{path}: object key {key!r} is not a string")
        name = str.__str__(key)
        if name in out:
            raise InputError(f"{path}: duplicate object key {name!r}")
        out[name] = to_json_value(value, f"{path}.{name}", depth + 1)
    return out


def parse_json(data: bytes) -> tuple[JsonValue, list[str]]:
    """Parse UTF-8 JSON bytes in the JCS data model; also return the repeated object keys.

    Integer literals within ±(2^53 − 1) become ``int``, larger ones the float64 they denote;
    of a repeated key the last value is kept (callers decide whether repeats are an error).
    :class:`InputError` if ``data`` is not UTF-8 JSON (the tokens NaN and Infinity are not).
    """
    repeated: list[str] = []

    def pairs(items: list[tuple[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key, value in items:
            if key in out:
                repeated.append(key)
            out[key] = value
        return out

    try:
        value: JsonValue = json.loads(
            data.decode("utf-8"),
            object_pairs_hook=pairs,
            parse_int=_integer_literal,
            parse_constant=_no_constant,
        )
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise InputError(f"not UTF-8 JSON: {_first_line(exc)}") from exc
    return value, repeated


def _integer_literal(text: str) -> int | float:
    # float(text) rounds monotonically, so it stays within the exact range iff the integer does.
    value = float(text)
    return int(text) if abs(value) <= _INT_LIMIT else value


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not JSON")


def _first_line(exc: BaseException) -> str:
    lines = str(exc).splitlines()
    return lines[0] if lines else type(exc).__name__
