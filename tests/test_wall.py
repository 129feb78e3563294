"""The checker wall: the checker side never imports the learner, torch, gymnasium or SB3."""

from __future__ import annotations

import ast
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHECKER_SIDE = (
    "schema",
    "systems",
    "interval",
    "check",
    "attest",
    "report",
    "drivers",
    "exchange",
    "monitor",
)
FORBIDDEN = (
    "torch",
    "gymnasium",
    "stable_baselines3",
    "abfcert.learn",
    "abfcert.torcs",
    "abfcert.control",
)


def _imports(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.append(node.module)
        elif (
            isinstance(node, ast.Call)
            and getattr(node.func, "attr", "") == "import_module"
            and node.args
        ):
            arg = node.args[0]
            if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                names.append(arg.value)
    return names


def test_no_forbidden_import_statements() -> None:
    bad = []
    for pkg in CHECKER_SIDE:
        for f in (ROOT / "abfcert" / pkg).rglob("*.py"):
            for name in _imports(f):
                if any(name == m or name.startswith(m + ".") for m in FORBIDDEN):
                    bad.append(f"{f.relative_to(ROOT)} imports {name}")
    assert not bad, "\n".join(bad)


def test_importing_the_checker_loads_none_of_the_learner() -> None:
    code = (
        "import sys, importlib, pkgutil, abfcert\n"
        f"for pkg in {CHECKER_SIDE!r}:\n"
        "    m = importlib.import_module('abfcert.' + pkg)\n"
        "    for info in pkgutil.walk_packages(m.__path__, m.__name__ + '.'):\n"
        "        importlib.import_module(info.name)\n"
        "import abfcert.cli.main, abfcert.api\n"
        f"bad = [n for n in sys.modules if any(n == f or n.startswith(f + '.') for f in {FORBIDDEN!r})]\n"
        "print(bad)\n"
        "sys.exit(1 if bad else 0)\n"
    )
    res = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300
    )
    assert res.returncode == 0, res.stdout + res.stderr


def test_import_linter_contract_is_kept() -> None:
    exe = shutil.which("lint-imports") or str(Path(sys.executable).with_name("lint-imports"))
    if not Path(exe).exists():
        return  # the dev extra installs it; the two tests above enforce the wall regardless
    res = subprocess.run([exe], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
