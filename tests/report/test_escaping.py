"""Strings from the certificate and the candidate are text, never markup."""

from __future__ import annotations

from tests.report.cases import HOSTILE
from tests.report.htmltext import parse


def test_script_in_certificate_strings_is_escaped(hostile):
    html = hostile.html
    assert hostile.statement["predicate"]["candidate"]["name"].startswith(HOSTILE)
    assert "<script" not in html.lower()
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    assert "<b>m</b>" not in html and "&lt;b&gt;m&lt;/b&gt;" in html
    assert "script" not in parse(html).tags


def test_escaped_strings_read_back_as_the_original_text(hostile):
    text = " ".join(parse(hostile.html).text)
    assert HOSTILE in text  # shown to the reader literally
    assert "$\\frac{1}{0}$" in text  # the trajectory's controller, in the table


def test_hostile_units_and_names_reach_the_figures_without_breaking_them(hostile):
    assert set(hostile.info.figures) >= {"barrier", "cells", "trajectories"}
