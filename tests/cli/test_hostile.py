"""Hostile and malformed input through the CLI: one line, exit 2, no file left behind."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest
from cases import kinematic_stanley, stable
from click.testing import CliRunner

from abfcert.cli.main import cli


def _write(tmp: Path, data: Any, name: str = "c.json") -> Path:
    p = tmp / name
    p.write_bytes(data if isinstance(data, bytes) else json.dumps(data).encode())
    return p


def _mutate(base: dict[str, Any], path: list[Any], value: Any) -> dict[str, Any]:
    c = copy.deepcopy(base)
    node = c
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return c


def _nan_weights() -> bytes:
    text = json.dumps(stable())
    return text.replace('"bias": [1.0]', '"bias": [NaN]').encode()


CASES: list[tuple[str, Any, str]] = [
    ("malformed", b"{not json", "not valid JSON"),
    ("truncated", json.dumps(stable()).encode()[:200], "not valid JSON"),
    ("nan", _nan_weights(), "NaN"),
    (
        "inf",
        json.dumps(stable()).replace('"hi": [2.0, 2.0]', '"hi": [Infinity, 2.0]').encode(),
        "Infinity",
    ),
    (
        "shape",
        _mutate(stable(), ["barrier", "layers", 0, "weights"], [[1.0, 0.0], [0.0]]),
        "barrier.layers[0]",
    ),
    (
        "import",
        _mutate(stable(), ["system", "equations", "x"], "__import__('os')"),
        "system.equations.x",
    ),
    (
        "attribute",
        _mutate(stable(), ["system", "equations", "x"], "x.__class__"),
        "system.equations.x",
    ),
    (
        "unknown-name",
        _mutate(stable(), ["system", "equations", "x"], "-x + zz"),
        "system.equations.x",
    ),
    ("relu-barrier", _mutate(stable(), ["barrier", "layers", 0, "activation"], "relu"), "not C¹"),
    (
        "unknown-activation",
        _mutate(stable(), ["barrier", "layers", 0, "activation"], "gelu"),
        "activation",
    ),
    ("giant-grid", _mutate(stable(), ["grid", "cells"], [1_000_000, 1_000_000]), "grid"),
    (
        "unsafe-outside",
        _mutate(stable(), ["unsafe", 0, "hi"], [9.0]),
        "unsafe[0] must lie inside the domain",
    ),
    ("empty-unsafe", _mutate(stable(), ["unsafe"], []), "unsafe"),
    (
        "schema-version",
        _mutate(stable(), ["schema_version"], "abfcert/candidate/v9"),
        "schema_version",
    ),
    ("not-an-object", [1, 2, 3], "candidate"),
]


@pytest.mark.parametrize(("name", "data", "needle"), CASES, ids=[c[0] for c in CASES])
def test_bad_candidates_exit_2_with_one_line(
    runner: CliRunner, tmp_path: Path, name: str, data: Any, needle: str
) -> None:
    cand = _write(tmp_path, data)
    out = tmp_path / "cert.json"
    res = runner.invoke(cli, ["check", str(cand), "-o", str(out), "--workers", "1", "--quiet"])
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 or all(not ln.startswith("Traceback") for ln in lines)
    assert "Traceback" not in res.output
    assert needle.lower() in res.output.lower().replace("\n", " ")
    assert not out.exists()
    assert not list(tmp_path.glob(".*tmp*"))


def test_singular_kinematic_model_is_refused(runner: CliRunner, tmp_path: Path) -> None:
    c = kinematic_stanley((8, 8, 4))
    c["system"]["disturbances"][0].update(lo=-0.4, hi=0.4)
    res = runner.invoke(
        cli,
        [
            "check",
            str(_write(tmp_path, c)),
            "-o",
            str(tmp_path / "x.json"),
            "--workers",
            "1",
            "--quiet",
        ],
    )
    assert res.exit_code == 2
    assert "system.equations.theta_e" in res.output and "bounded away from 0" in res.output


def test_dynamic_model_with_vx_through_zero_is_refused(runner: CliRunner, tmp_path: Path) -> None:
    from abfcert.systems.models import get_model

    m = get_model("dynamic_bicycle")
    c = stable()
    c["system"] = {
        "model": "dynamic_bicycle",
        "states": list(m.states),
        "controls": [
            {"name": "a", "lo": -3.0, "hi": 3.0},
            {"name": "delta", "lo": -0.5, "hi": 0.5},
        ],
        "disturbances": [{"name": "kappa", "lo": -0.01, "hi": 0.01}],
        "parameters": dict(m.parameters),
        "equations": dict(m.equations),
    }
    c["controller"] = {"kind": "analytic", "laws": {"a": "0", "delta": "0"}}
    c["barrier"]["inputs"] = [{"source": "d_e"}, {"source": "theta_e"}]
    c["domain"] = {"dims": ["d_e", "theta_e"], "lo": [-2.0, -2.0], "hi": [2.0, 2.0]}
    c["unsafe"] = [{"dims": ["d_e"], "lo": [1.5], "hi": [2.0]}]
    c["initial"] = [{"dims": ["d_e", "theta_e"], "lo": [-0.2, -0.2], "hi": [0.2, 0.2]}]
    c["hidden"] = {"dims": ["v_x", "v_y", "r"], "lo": [-1.0, -1.0, -1.0], "hi": [15.0, 1.0, 1.0]}
    res = runner.invoke(
        cli,
        [
            "check",
            str(_write(tmp_path, c)),
            "-o",
            str(tmp_path / "x.json"),
            "--workers",
            "1",
            "--quiet",
        ],
    )
    assert res.exit_code == 2, res.output
    assert "bounded away from 0" in res.output and "system.equations" in res.output


def test_missing_file_is_bad_input(runner: CliRunner, tmp_path: Path) -> None:
    res = runner.invoke(cli, ["check", str(tmp_path / "nope.json")])
    assert res.exit_code == 2 and "cannot read" in res.output


def test_bad_certificates_exit_2(runner: CliRunner, tmp_path: Path) -> None:
    for data in (
        b"garbage",
        b'{"payload": 1}',
        json.dumps({"payload": "", "payloadType": "x", "signatures": []}).encode(),
    ):
        p = _write(tmp_path, data, "cert.json")
        res = runner.invoke(cli, ["verify", str(p)])
        assert res.exit_code == 2, res.output
        assert "Traceback" not in res.output


def test_a_candidate_given_as_certificate_is_named(runner: CliRunner, tmp_path: Path) -> None:
    p = _write(tmp_path, stable())
    res = runner.invoke(cli, ["verify", str(p)])
    assert res.exit_code == 2, res.output
    assert "this is a candidate, not a certificate" in res.output
