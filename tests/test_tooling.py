"""The tooling the project promises, run as tests so CI enforces it: ruff (lint and format)
over the tree, and mypy --strict over the checker side and the exchange package (the configured
strict modules)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
STRICT = ["schema", "systems", "interval", "check", "attest", "exchange", "monitor"]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(args, cwd=ROOT, capture_output=True, text=True, check=False)


def _tool(name: str) -> str:
    exe = shutil.which(name, path=str(Path(sys.executable).parent)) or shutil.which(name)
    if exe is None:
        pytest.skip(f"{name} is not installed (pip install -e '.[dev]')")
    return exe


def test_ruff_lint_clean() -> None:
    res = _run(_tool("ruff"), "check", "--no-cache", ".")
    assert res.returncode == 0, res.stdout + res.stderr


def test_ruff_format_clean() -> None:
    res = _run(_tool("ruff"), "format", "--check", "--no-cache", ".")
    assert res.returncode == 0, res.stdout + res.stderr


def test_mypy_strict_on_the_checker_side() -> None:
    mypy = _tool("mypy")
    res = _run(mypy, "--no-incremental", *[f"abfcert/{m}" for m in STRICT])
    assert res.returncode == 0, res.stdout + res.stderr


def test_the_checker_side_is_configured_strict() -> None:
    import tomllib

    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    strict = {
        m for o in cfg["tool"]["mypy"].get("overrides", []) if o.get("strict") for m in o["module"]
    }
    assert {f"abfcert.{m}.*" for m in STRICT} <= strict
