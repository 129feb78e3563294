"""``abfcert monitor build|run`` end to end, and hostile input: one line, exit 2, nothing
half-written."""

from __future__ import annotations

import base64
import csv
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner

from abfcert import attest
from abfcert.cli.main import cli
from abfcert.monitor import Monitor
from abfcert.monitor.simulate import corner_rule, simulate
from tests.builders import to_bytes
from tests.monitor import systems
from tests.monitor.replay import problem


@pytest.fixture(scope="module")
def flow(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("monitor-cli")
    attest.generate_keypair(d / "k.key", d / "k.pub")
    (d / "c.json").write_bytes(to_bytes(systems.drift()))
    r = CliRunner()
    res = r.invoke(cli, ["check", str(d / "c.json"), "-o", str(d / "cert.json"), "--key",
                         str(d / "k.key"), "--workers", "1", "--quiet"])  # fmt: skip
    assert res.exit_code in (0, 1), res.output
    res = r.invoke(
        cli,
        ["monitor", "build", str(d / "cert.json"), "--candidate", str(d / "c.json"),
         "--steps", "20", "-o", str(d / "m.json"), "--key", str(d / "k.key"),
         "--workers", "1", "--quiet"],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "safe for 20 steps" in res.output
    return {
        "dir": d,
        "candidate": d / "c.json",
        "certificate": d / "cert.json",
        "monitor": d / "m.json",
        "key": d / "k.key",
        "pub": d / "k.pub",
    }


def _trace(path: Path, rows: np.ndarray, *, timed: bool = True, dt: float = 0.05) -> Path:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "x", "y", "extra"] if timed else ["y", "x"])
        for i, (x, y) in enumerate(rows):
            w.writerow([i * dt, x, y, "ignored"] if timed else [y, x])
    return path


def _run(flow: dict[str, Path], trace: Path, *extra: str) -> Any:
    return CliRunner().invoke(
        cli,
        ["monitor", "run", str(flow["monitor"]), str(trace), "--pubkey", str(flow["pub"]), *extra],
    )


def test_a_trace_that_reaches_a_leak_alerts_ahead(flow: dict[str, Path]) -> None:
    p = problem(flow["candidate"].read_bytes())
    sim = simulate(p, np.array([[-0.5, 0.05]]), 60, 0.05, corner_rule(p, np.ones((1, 1))))
    trace = _trace(flow["dir"] / "t.csv", sim.samples[0])
    res = _run(flow, trace, "--json", str(flow["dir"] / "alerts.json"))
    assert res.exit_code == 1, res.output
    assert "ending in danger" in res.output
    doc = json.loads((flow["dir"] / "alerts.json").read_text())
    first = doc["alerts"][0]
    assert first["reached_danger"] and first["lead_steps"] > first["steps_at_start"]
    assert first["lead_seconds"] == pytest.approx(first["lead_steps"] * 0.05)
    assert doc["summary"]["contradicted_rows"] == []
    # the same as JSON on stdout
    res = _run(flow, trace, "--json", "-")
    assert json.loads(res.output)["alerts"] == doc["alerts"]


def test_a_quiet_trace_exits_0(flow: dict[str, Path]) -> None:
    mon = Monitor.load(flow["monitor"], [attest.load_public_key(flow["pub"])])
    safe = np.flatnonzero(mon.levels.ravel() == mon.steps + 1)
    lo, hi = mon.grid.boxes(safe[:1])
    rows = np.repeat(0.5 * (lo + hi), 3, axis=0)
    res = _run(flow, _trace(flow["dir"] / "quiet.csv", rows, timed=False))
    assert res.exit_code == 0, res.output
    assert "0 alerts" in res.output


def test_jsonl_traces(flow: dict[str, Path]) -> None:
    path = flow["dir"] / "t.jsonl"
    path.write_text('{"x": -0.5, "y": 0.0, "t": 0}\n\n{"x": 1.9, "y": 1.9, "t": 0.05}\n')
    res = _run(flow, path, "--json", "-")
    assert res.exit_code == 1
    doc = json.loads(res.output)
    assert doc["trace"]["rows"] == 2 and doc["alerts"][-1]["danger_row"] == 1


def _one_line_2(res: Any, needle: str) -> None:
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in res.output, res.output
    assert needle.lower() in res.output.lower(), res.output


@pytest.mark.parametrize(
    ("name", "text", "needle"),
    [
        ("nan.csv", "x,y\n0.1,nan\n", "row 1: y is not a finite number"),
        ("inf.csv", "x,y\n0.1,0\ninf,0\n", "row 2: x is not a finite number"),
        ("text.csv", "x,y\n0.1,zero\n", "not a number"),
        ("missing.csv", "x,z\n0.1,0\n", "no column 'y'"),
        ("ragged.csv", "x,y\n0.1\n", "1 fields"),
        ("empty.csv", "", "empty"),
        ("time.csv", "t,x,y\n0,0,0\n0,0,0\n", "strictly increasing"),
        ("bad.jsonl", '{"x": 0, "y": NaN}\n', "nan"),
        ("list.jsonl", "[1, 2]\n", "not a JSON object"),
        ("bool.jsonl", '{"x": true, "y": 0}\n', "not a number"),
        ("trace.txt", "x,y\n0,0\n", ".csv or .jsonl"),
    ],
)
def test_hostile_traces(flow: dict[str, Path], name: str, text: str, needle: str) -> None:
    path = flow["dir"] / name
    path.write_text(text)
    _one_line_2(_run(flow, path, "--json", str(flow["dir"] / f"{name}.out")), needle)
    assert not (flow["dir"] / f"{name}.out").exists()


def test_a_tampered_monitor_is_bad_input(flow: dict[str, Path]) -> None:
    env = json.loads(flow["monitor"].read_bytes())
    payload = bytearray(base64.b64decode(env["payload"]))
    payload[100] ^= 4
    env["payload"] = base64.b64encode(bytes(payload)).decode()
    bad = flow["dir"] / "tampered.json"
    bad.write_text(json.dumps(env))
    trace = _trace(flow["dir"] / "ok.csv", np.zeros((2, 2)))
    res = CliRunner().invoke(
        cli, ["monitor", "run", str(bad), str(trace), "--pubkey", str(flow["pub"])]
    )
    _one_line_2(res, "does not verify")


def test_a_horizon_beyond_n_is_bad_input(flow: dict[str, Path]) -> None:
    trace = _trace(flow["dir"] / "ok2.csv", np.zeros((2, 2)))
    _one_line_2(_run(flow, trace, "--horizon", "21"), "horizon")


def _build(flow: dict[str, Path], out: Path, *args: str) -> Any:
    return CliRunner().invoke(
        cli,
        ["monitor", "build", *args, "-o", str(out), "--workers", "1", "--quiet"],
    )


def test_build_refuses_a_certificate_that_does_not_verify(flow: dict[str, Path]) -> None:
    out = flow["dir"] / "never.json"
    res = _build(flow, out, str(flow["certificate"]), "--candidate", str(flow["candidate"]))
    _one_line_2(res, "does not verify")  # signed by k.key, checked against the example key
    assert not out.exists()


def test_build_refuses_another_candidate(flow: dict[str, Path]) -> None:
    other = flow["dir"] / "other.json"
    other.write_bytes(to_bytes(systems.leaky()))
    out = flow["dir"] / "never2.json"
    res = _build(
        flow, out, str(flow["certificate"]), "--candidate", str(other), "--key", str(flow["key"])
    )
    _one_line_2(res, "not the certified one")
    assert not out.exists()


def test_build_needs_dt_for_a_continuous_loop(flow: dict[str, Path]) -> None:
    cont = json.loads(flow["candidate"].read_bytes())
    cont["loop"] = {"kind": "continuous"}
    path = flow["dir"] / "cont.json"
    path.write_text(json.dumps(cont))
    out = flow["dir"] / "never3.json"
    res = _build(
        flow, out, str(flow["certificate"]), "--candidate", str(path), "--key", str(flow["key"])
    )
    _one_line_2(res, "--dt")
    assert not out.exists()


@pytest.mark.parametrize("refine", ["1,x", "0,1", "65,1"])
def test_build_refuses_bad_refinement_factors(flow: dict[str, Path], refine: str) -> None:
    out = flow["dir"] / "never4.json"
    res = _build(flow, out, str(flow["certificate"]), "--candidate", str(flow["candidate"]),
                 "--key", str(flow["key"]), "--grid-refine", refine)  # fmt: skip
    _one_line_2(res, "--grid-refine")
    assert not out.exists()


def test_build_refuses_to_overwrite_its_inputs(flow: dict[str, Path]) -> None:
    res = _build(flow, flow["candidate"], str(flow["certificate"]), "--candidate",
                 str(flow["candidate"]), "--key", str(flow["key"]))  # fmt: skip
    _one_line_2(res, "overwrite the input")
    res = _build(flow, flow["dir"] / "no" / "m.json", str(flow["certificate"]), "--candidate",
                 str(flow["candidate"]), "--key", str(flow["key"]))  # fmt: skip
    _one_line_2(res, "does not exist")
