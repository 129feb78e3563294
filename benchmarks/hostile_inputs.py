"""Every case of the hostile-input corpus (tests/cli/hostile_cases.py) as a real `abfcert check`
subprocess: exit code, wall time, the number of stderr lines that are not the one-line error,
and whether a file was written on exit 2. The promise (issue #10) is under 5 s a case, one line,
no warnings. Prints a table and writes benchmarks/results/hostile_inputs.json.

    python benchmarks/hostile_inputs.py [--all]   # --all: also every 1e308/subnormal variant
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "hostile_inputs.json"
sys.path[:0] = [str(ROOT / "tests" / "cli"), str(ROOT / "tests"), str(ROOT / "tests" / "check")]

from hostile_cases import Case, corpus, named  # noqa: E402


def run(case: Case, tmp: Path) -> dict[str, object]:
    cand = tmp / "candidate.json"
    cand.write_bytes(case.data)
    out = tmp / "cert.json"
    (tmp / "adir").mkdir()
    subst = {"{cand}": str(cand), "{out}": str(out)}
    extra = [subst.get(a, a).replace("{dir}", str(tmp / "adir")) for a in case.args]
    args = [sys.executable, "-m", "abfcert", "check", str(cand), "--quiet", *extra]
    if "-o" not in extra:
        args += ["-o", str(out)]
    t0 = time.perf_counter()
    res = subprocess.run(args, capture_output=True, text=True, timeout=600)
    wall = time.perf_counter() - t0
    err = [ln for ln in res.stderr.splitlines() if ln.strip()]
    written = [p.name for p in tmp.iterdir() if p.name not in ("candidate.json", "adir")]
    return {
        "case": case.name,
        "exit": res.returncode,
        "seconds": round(wall, 2),
        "stderr_lines": len(err),
        "error": err[0] if res.returncode == 2 and err else None,
        "extra_stderr_lines": max(0, len(err) - (1 if res.returncode == 2 else 0)),
        "file_written_on_exit_2": bool(written) if res.returncode == 2 else None,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--all", action="store_true", help="every generated variant too")
    cases = corpus() if ap.parse_args().all else named()
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for k, case in enumerate(cases):
            tmp = Path(d) / f"c{k}"
            tmp.mkdir()
            rows.append(run(case, tmp))
            r = rows[-1]
            print(
                f"{r['seconds']:6.2f} s  exit {r['exit']}  extra stderr {r['extra_stderr_lines']}  "
                f"{case.name}"
            )
    worst = max(float(r["seconds"]) for r in rows)  # type: ignore[arg-type]
    summary = {
        "cases": len(rows),
        "max_seconds": worst,
        "over_5_seconds": [r["case"] for r in rows if float(r["seconds"]) > 5.0],  # type: ignore[arg-type]
        "with_extra_stderr": [r["case"] for r in rows if r["extra_stderr_lines"]],
        "exit_3": [r["case"] for r in rows if r["exit"] == 3],
        "file_written_on_exit_2": [r["case"] for r in rows if r["file_written_on_exit_2"]],
        "machine": {"python": platform.python_version(), "platform": platform.platform()},
        "rows": rows,
    }
    OUT.write_text(json.dumps(summary, indent=1) + "\n")
    print(
        f"{len(rows)} cases, slowest {worst:.2f} s; over 5 s: {summary['over_5_seconds']}; "
        f"extra stderr: {summary['with_extra_stderr']}; exit 3: {summary['exit_3']}"
    )
    print(f"wrote {OUT.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
