"""RFC 8785 canonical JSON: known answers, refusals, and idempotence."""

from __future__ import annotations

import json
import math
from collections import OrderedDict
from enum import StrEnum
from types import MappingProxyType

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from abfcert.attest import canonicalize
from abfcert.attest.canonical import MAX_DEPTH, parse_json
from abfcert.errors import InputError

json_scalars = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**53) + 1, max_value=2**53 - 1)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text()
)
json_values = st.recursive(
    json_scalars,
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(), inner, max_size=5),
    max_leaves=30,
)


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        ({"b": 1, "a": [1.0, "x", None, True]}, b'{"a":[1,"x",null,true],"b":1}'),
        (-0.0, b"0"),
        (1e21, b"1e+21"),
        (1e-7, b"1e-7"),
        (0.000001, b"0.000001"),
        (333333333.33333329, b"333333333.3333333"),
        (5e-324, b"5e-324"),
        (1.7976931348623157e308, b"1.7976931348623157e+308"),
        (2**53 - 1, b"9007199254740991"),
        ('\u2028\n"\\\x01é', b'"\xe2\x80\xa8\\n\\"\\\\\\u0001\xc3\xa9"'),
        ((1, (2,)), b"[1,[2]]"),
        (OrderedDict([("z", 1), ("a", 2)]), b'{"a":2,"z":1}'),
        (MappingProxyType({"k": []}), b'{"k":[]}'),
    ],
)
def test_known_answers(value: object, expected: bytes) -> None:
    assert canonicalize(value) == expected


def test_keys_sort_by_utf16_code_units() -> None:
    # RFC 8785 §3.2.3: U+1F600 (surrogates D83D DE00) sorts before U+FB33 in UTF-16,
    # after it in code-point order.
    keys = ["\u20ac", "\r", "\ufb33", "1", "\U0001f600", "\u0080", "\u00f6"]
    out = canonicalize(dict.fromkeys(keys, 0)).decode("utf-8")
    order = ["\r", "1", "\u0080", "\u00f6", "\u20ac", "\U0001f600", "\ufb33"]
    assert out == "{" + ",".join(json.dumps(k, ensure_ascii=False) + ":0" for k in order) + "}"


@pytest.mark.parametrize(
    "value",
    [
        math.nan,
        math.inf,
        -math.inf,
        {"a": [1, {"b": math.nan}]},
        2**53,
        -(2**53),
        {1: "x"},
        {("a",): 1},
        {1, 2},
        b"bytes",
        object(),
        complex(1, 2),
        "\ud800",
    ],
)
def test_refuses_non_json(value: object) -> None:
    with pytest.raises(InputError):
        canonicalize(value)


def test_refusal_names_the_position() -> None:
    with pytest.raises(InputError, match=r"\$\.predicate\.cells\[2\]"):
        canonicalize({"predicate": {"cells": [0.0, 1.0, math.inf]}})


def test_refuses_deep_nesting_cleanly() -> None:
    deep: object = 0
    for _ in range(MAX_DEPTH + 5):
        deep = [deep]
    with pytest.raises(InputError, match="nested deeper"):
        canonicalize(deep)


def test_subclasses_cannot_change_what_is_written() -> None:
    class Loud(str):
        def __str__(self) -> str:
            return "LOUD"

    class Colour(StrEnum):
        RED = "red"

    class Half(float):
        def __float__(self) -> float:
            return 0.5

    assert canonicalize([Loud("quiet"), Colour.RED, Half(2.0)]) == b'["quiet","red",2]'


def test_colliding_subclass_keys_are_refused() -> None:
    class Key(str):
        def __hash__(self) -> int:
            return id(self)

        def __eq__(self, other: object) -> bool:
            return self is other

    with pytest.raises(InputError, match="duplicate"):
        canonicalize({Key("a"): 1, Key("a"): 2})


@settings(deadline=None, max_examples=200)
@given(json_values)
def test_canonical_form_is_a_fixed_point_and_exact(value: object) -> None:
    data = canonicalize(value)
    parsed, repeated = parse_json(data)
    assert canonicalize(parsed) == data
    assert parsed == value
    assert repeated == []


@pytest.mark.parametrize("x", [2.0**53, -(2.0**53), 1e20, 123456789012345680000.0, 2.0**60])
def test_integral_floats_beyond_2_53_read_back_as_themselves(x: float) -> None:
    data = canonicalize([x])
    assert b"." not in data and b"e" not in data
    parsed, _ = parse_json(data)
    assert parsed == [x]
    assert canonicalize(parsed) == data


@pytest.mark.parametrize(
    ("text", "value"),
    [
        (b"9007199254740991", 2**53 - 1),
        (b"-9007199254740991", -(2**53) + 1),
        (b"9007199254740993", 2.0**53),
        (b"1" + b"0" * 400, math.inf),
        (b"1e999", math.inf),
    ],
)
def test_parse_json_reads_numbers_as_float64(text: bytes, value: float) -> None:
    parsed, _ = parse_json(text)
    assert parsed == value
    assert isinstance(parsed, int) == isinstance(value, int)


def test_parse_json_reports_repeated_keys() -> None:
    assert parse_json(b'{"a":1,"b":{"a":2,"a":3},"a":4}') == ({"a": 4, "b": {"a": 3}}, ["a", "a"])


@pytest.mark.parametrize("text", [b"NaN", b"[Infinity]", b"-Infinity", b"\xff", b"{", b""])
def test_parse_json_refuses_non_json(text: bytes) -> None:
    with pytest.raises(InputError, match="not UTF-8 JSON"):
        parse_json(text)
