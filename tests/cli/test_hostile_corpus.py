"""The hostile-input corpus through the CLI: each case ends in exit 2 with one line naming the
field (no file written), or in a sound verdict (exit 0/1, a certificate that verifies); never a
traceback, never a warning. Times are measured in benchmarks/hostile_inputs.py."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest
from click.testing import CliRunner
from hostile_cases import Case, corpus, named, small_stable

from abfcert.cli.main import cli

CORPUS = corpus()


def _args(case: Case, tmp: Path) -> tuple[list[str], Path, Path]:
    cand = tmp / "candidate.json"
    cand.write_bytes(case.data)
    out = tmp / "cert.json"
    (tmp / "adir").mkdir()
    subst = {"{cand}": str(cand), "{out}": str(out), "{dir}": str(tmp / "adir")}
    extra = [subst.get(a, a) for a in case.args]
    extra = [a.replace("{dir}", str(tmp / "adir")) for a in extra]
    base = ["check", str(cand), "--workers", "1", "--quiet"]
    if "-o" not in extra:
        base += ["-o", str(out)]
    return base + extra, cand, out


def run_case(case: Case, tmp: Path) -> tuple[int, str, list[str], Path, Path]:
    args, cand, out = _args(case, tmp)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = CliRunner().invoke(cli, args)
    return res.exit_code, res.output, [str(w.message) for w in caught], cand, out


@pytest.mark.parametrize("case", CORPUS, ids=[c.name for c in CORPUS])
def test_hostile_input_is_refused_in_one_line_or_checked_soundly(
    case: Case, tmp_path: Path
) -> None:
    code, output, caught, cand, out = run_case(case, tmp_path)
    assert "Traceback" not in output and "internal error" not in output, output
    assert not caught, caught[:3]
    assert code in case.exits, output
    leftovers = [p.name for p in tmp_path.iterdir() if p.name not in ("candidate.json", "adir")]
    if code == 2:
        lines = [ln for ln in output.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("error: "), output
        assert case.needle in lines[0], lines[0]
        assert not leftovers, leftovers
        assert cand.read_bytes() == case.data  # never overwritten
    else:
        assert out.is_file(), output
        res = CliRunner().invoke(cli, ["verify", str(out), "--candidate", str(cand)])
        assert res.exit_code == 0, res.output


def test_output_paths_are_checked_before_any_work(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import abfcert.api

    def never(*a: object, **k: object) -> None:
        raise AssertionError("the check ran although an output path was unusable")

    monkeypatch.setattr(abfcert.api, "check_bytes", never)
    for k, case in enumerate(named()):
        if case.name.startswith(("-o ", "--report ")):
            (tmp_path / f"case{k}").mkdir()
            assert run_case(case, tmp_path / f"case{k}")[0] == 2


def test_real_process_prints_no_warnings_even_from_workers(tmp_path: Path) -> None:
    """In a real process with a pool of two workers (chunks of 20 cells), overflow inside the
    bounds stays quiet: stderr is empty and stdout is the summary."""
    import json
    import subprocess
    import sys

    c = small_stable()
    c["barrier"]["layers"][0]["weights"][0][0] = 1e308
    cand = tmp_path / "c.json"
    cand.write_text(json.dumps(c))
    cmd = [sys.executable, "-m", "abfcert", "check", str(cand), "-o", str(tmp_path / "o.json")]
    res = subprocess.run(
        [*cmd, "--workers", "2", "--chunk-size", "20", "--quiet"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode in (0, 1), res.stderr
    assert res.stderr == "", res.stderr
    assert "verdict:" in res.stdout


def test_report_of_an_unknown_key_says_so_first_and_exits_1(tmp_path: Path) -> None:
    import re

    from abfcert import attest

    cand = tmp_path / "c.json"
    cand.write_bytes(json_bytes(small_stable()))
    attest.generate_keypair(tmp_path / "k.key", tmp_path / "k.pub")
    runner = CliRunner()
    args = ["check", str(cand), "-o", str(tmp_path / "cert.json"), "--workers", "1", "--quiet"]
    assert runner.invoke(cli, [*args, "--key", str(tmp_path / "k.key")]).exit_code == 0
    res = runner.invoke(
        cli, ["report", str(tmp_path / "cert.json"), "-o", str(tmp_path / "r.html")]
    )
    assert res.exit_code == 1 and "NOT VERIFIED" in res.output
    html = (tmp_path / "r.html").read_text()
    banner = html[html.index('<section id="verdict"') :]
    assert banner.index("SIGNATURE NOT VERIFIED") < banner.index("data-evidence")
    assert re.search(r"<title>[^<]*NOT VERIFIED", html)
    shown = runner.invoke(cli, ["show", str(tmp_path / "cert.json")])
    assert shown.exit_code == 1


def json_bytes(c: object) -> bytes:
    import json

    return json.dumps(c).encode()
