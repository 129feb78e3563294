"""``train barrier --set KEY=VALUE``: typed overrides of the preset's barrier settings."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

from abfcert.errors import InputError
from abfcert.learn.adversarial import BarrierConfig
from abfcert.learn.overrides import apply_overrides


def test_overrides_parse_each_field_as_its_type_nested_ones_too() -> None:
    cfg = apply_overrides(
        BarrierConfig(),
        ["initial_weight=5", "max_rounds=7", "speed_check=false", "weights.m_l=0.75"],
    )
    assert cfg.initial_weight == 5.0 and isinstance(cfg.initial_weight, float)
    assert cfg.max_rounds == 7 and cfg.speed_check is False and cfg.weights.m_l == 0.75
    assert apply_overrides(cfg, ["safe.n_safe=123"]).safe.n_safe == 123
    assert apply_overrides(cfg, ["max_rounds=1", "max_rounds=2"]).max_rounds == 2  # in order
    assert apply_overrides(cfg, []) is cfg


@pytest.mark.parametrize(
    ("item", "says"),
    [
        ("initial_weigth=5", "no setting 'initial_weigth'"),
        ("max_rounds=2.5", "not an integer"),
        ("side_check=-1", "is negative"),
        ("initial_weight=nan", "not finite"),
        ("initial_weight=__import__('os')", "not a number"),
        ("speed_check=maybe", "not a bool"),
        ("loop_check=sampled", "not a number or a bool"),
        ("safe=1", "not a number or a bool"),
        ("max_rounds.x=1", "has no fields"),
        ("max_rounds", "expected KEY=VALUE"),
        ("=3", "expected KEY=VALUE"),
    ],
)
def test_bad_overrides_are_one_line_input_errors(item: str, says: str) -> None:
    with pytest.raises(InputError, match=says.replace("(", r"\(").replace(")", r"\)")) as e:
        apply_overrides(BarrierConfig(), [item])
    assert "\n" not in str(e.value)


@pytest.mark.learn
def test_cli_records_the_overrides_and_refuses_bad_ones(tmp_path: Path) -> None:
    pytest.importorskip("torch")
    pytest.importorskip("sklearn")
    from abfcert.cli.main import cli
    from abfcert.learn.policy import save_policy

    from .helpers import dynamic_linear_controller

    pol = tmp_path / "policy.json"
    save_policy(pol, dynamic_linear_controller(), {}, "test")
    out = tmp_path / "candidate.json"
    base = ["train", "barrier", "--system", "dynamic5", "--policy", str(pol), "-o", str(out)]
    base += ["--toy", "--rounds", "0", "--workers", "1", "--no-final-check", "--no-speed-check"]
    sets = ["--set", "initial_weight=2.5", "--set", "weights.m_l=0.75"]
    r = CliRunner().invoke(cli, [*base, *sets, "--run-dir", str(tmp_path / "run")])
    assert r.exit_code == 0, r.output
    doc: dict[str, Any] = json.loads(out.read_text())
    assert "--set initial_weight=2.5 --set weights.m_l=0.75" in doc["provenance"]["command"]
    settings = doc["provenance"]["settings"]
    assert settings["initial_weight"] == 2.5 and settings["weights.m_l"] == 0.75

    out.unlink()
    bad = CliRunner().invoke(cli, [*base, "--set", "initial_weigth=1"])
    assert bad.exit_code == 2 and "no setting 'initial_weigth'" in bad.output
    assert "Traceback" not in bad.output and not out.exists()
