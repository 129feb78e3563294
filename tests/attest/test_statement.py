"""in-toto Statement v1 construction and structural checks."""

from __future__ import annotations

from typing import Any

import pytest

from abfcert.attest import STATEMENT_TYPE, make_statement
from abfcert.attest.statement import statement_problem
from abfcert.errors import InputError

from .helpers import STATEMENT

SHA = "0123456789abcdef" * 4


def test_make_statement_shape() -> None:
    assert make_statement("c.json", SHA, "https://abfcert.example/v1", {"eps": 0.5}) == {
        "_type": "https://in-toto.io/Statement/v1",
        "subject": [{"name": "c.json", "digest": {"sha256": SHA}}],
        "predicateType": "https://abfcert.example/v1",
        "predicate": {"eps": 0.5},
    }
    assert STATEMENT_TYPE == "https://in-toto.io/Statement/v1"


@pytest.mark.parametrize(
    ("name", "sha", "ptype", "predicate"),
    [
        ("", SHA, "t", {}),
        ("c", SHA.upper(), "t", {}),
        ("c", SHA[:-1], "t", {}),
        ("c", SHA + "0", "t", {}),
        ("c", "g" * 64, "t", {}),
        ("c", SHA + "\n", "t", {}),
        ("c", SHA, "", {}),
        ("c", SHA, "t", [1]),
        (1, SHA, "t", {}),
    ],
)
def test_make_statement_refuses_malformed_fields(
    name: Any, sha: Any, ptype: Any, predicate: Any
) -> None:
    with pytest.raises(InputError):
        make_statement(name, sha, ptype, predicate)


def test_made_statements_pass_the_check() -> None:
    assert statement_problem(make_statement("c", SHA, "t", {})) is None
    assert statement_problem(STATEMENT) is None


@pytest.mark.parametrize(
    ("obj", "fragment"),
    [
        ([], "array"),
        (None, "null"),
        ({**STATEMENT, "_type": "x"}, "_type"),
        ({**STATEMENT, "subject": None}, "subject"),
        ({**STATEMENT, "subject": [1]}, "subject[0]"),
        ({**STATEMENT, "subject": [{"name": 3, "digest": {"a": "b"}}]}, "name"),
        ({**STATEMENT, "subject": [{"digest": {}}]}, "digest"),
        ({**STATEMENT, "subject": [{"digest": {"sha256": None}}]}, "digest"),
        ({**STATEMENT, "predicateType": 5}, "predicateType"),
        ({**STATEMENT, "predicate": "x"}, "predicate"),
    ],
)
def test_statement_problems_are_named(obj: object, fragment: str) -> None:
    problem = statement_problem(obj)
    assert problem is not None and fragment in problem
