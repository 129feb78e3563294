"""Where the report templates live: next to the package in a checkout, inside it in a wheel.

An editable install (or a plain checkout on ``sys.path``) reads ``<repo>/templates``; a wheel
ships the same directory as ``abfcert/_shipped/templates`` (``pyproject.toml`` force-includes
it). The shipped copy wins, so an installed package never picks up a stray ``templates/``
directory that happens to sit beside it in ``site-packages``.
"""

from __future__ import annotations

from pathlib import Path

from abfcert.errors import AbfcertError

MAIN_TEMPLATE = "report.html"
_PACKAGE = Path(__file__).resolve().parents[1]


def candidate_dirs(package: Path = _PACKAGE) -> tuple[Path, Path]:
    """The two places looked at, in order: the wheel's copy, then the checkout's."""
    return package / "_shipped" / "templates", package.parent / "templates"


def templates_dir(package: Path = _PACKAGE) -> Path:
    """The first candidate directory holding :data:`MAIN_TEMPLATE`.

    The checkout's ``templates/`` only counts beside a ``pyproject.toml``: that is what makes
    it this project's directory rather than someone else's.
    """
    shipped, checkout = candidate_dirs(package)
    if (shipped / MAIN_TEMPLATE).is_file():
        return shipped
    if (checkout / MAIN_TEMPLATE).is_file() and (checkout.parent / "pyproject.toml").is_file():
        return checkout
    raise AbfcertError(
        f"report templates not found (looked for {MAIN_TEMPLATE} in {shipped} and {checkout}); "
        "reinstall abfcert"
    )
