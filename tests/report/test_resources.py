"""The template locator: the wheel's copy first, the checkout's only beside a pyproject.toml."""

from __future__ import annotations

from pathlib import Path

import pytest

from abfcert.errors import AbfcertError
from abfcert.report.resources import MAIN_TEMPLATE, templates_dir

REPO = Path(__file__).resolve().parents[2]


def _tree(tmp_path: Path, *, shipped: bool, checkout: bool, pyproject: bool) -> Path:
    pkg = tmp_path / "site" / "abfcert"
    pkg.mkdir(parents=True)
    if shipped:
        (pkg / "_shipped" / "templates").mkdir(parents=True)
        (pkg / "_shipped" / "templates" / MAIN_TEMPLATE).write_text("shipped")
    if checkout:
        (tmp_path / "site" / "templates").mkdir()
        (tmp_path / "site" / "templates" / MAIN_TEMPLATE).write_text("checkout")
    if pyproject:
        (tmp_path / "site" / "pyproject.toml").write_text("")
    return pkg


def test_this_checkout_finds_its_templates():
    d = templates_dir()
    assert (d / MAIN_TEMPLATE).is_file()
    assert d in (REPO / "templates", REPO / "abfcert" / "_shipped" / "templates")


def test_wheel_copy_wins(tmp_path):
    pkg = _tree(tmp_path, shipped=True, checkout=True, pyproject=True)
    assert templates_dir(pkg) == pkg / "_shipped" / "templates"


def test_checkout_copy_needs_a_pyproject(tmp_path):
    pkg = _tree(tmp_path, shipped=False, checkout=True, pyproject=True)
    assert templates_dir(pkg) == tmp_path / "site" / "templates"
    stray = _tree(tmp_path / "other", shipped=False, checkout=True, pyproject=False)
    with pytest.raises(AbfcertError, match="report templates not found"):
        templates_dir(stray)


def test_every_template_is_in_the_shipped_tree():
    names = {
        p.relative_to(REPO / "templates").as_posix()
        for p in (REPO / "templates").rglob("*")
        if p.is_file()
    }
    assert {"report.html", "macros.html", "report.css", "sections/verdict.html"} <= names
