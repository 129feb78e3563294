"""Promises of the project itself: generated schemas, the README quick start, CI."""

from __future__ import annotations

import re
from pathlib import Path

from abfcert.schema.generate import write_schemas

ROOT = Path(__file__).resolve().parents[1]


def test_committed_json_schemas_match_the_models() -> None:
    changed = write_schemas(ROOT / "schemas", check_only=True)
    assert not changed, f"regenerate with `abfcert schema generate`: {changed}"


def _quick_start() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```bash\n(.*?)\n```", section, flags=re.S)


def test_readme_quick_start_is_two_commands() -> None:
    cmds = _quick_start()
    assert len(cmds) == 2 and all("\n" not in c for c in cmds)
    assert "abfcert check certificates/" in cmds[0]
    assert "pytest" in cmds[1]


def test_ci_runs_the_readme_test_command_verbatim() -> None:
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert _quick_start()[1] in ci.splitlines()


def test_the_main_job_candidate_exists() -> None:
    cmd = _quick_start()[0]
    path = re.search(r"abfcert check (\S+)", cmd)
    assert path and (ROOT / path.group(1)).is_file()
