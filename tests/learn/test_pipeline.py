"""The whole pipeline at toy sizes: SAC policy, data, barrier, adversarial rounds, final check,
run folder and resume, and the CLI commands."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")
pytest.importorskip("sklearn")

from click.testing import CliRunner

from abfcert.cli.main import cli
from abfcert.learn import presets
from abfcert.learn.adversarial import run_barrier
from abfcert.learn.policy import save_policy, train_policy
from abfcert.learn.runfolder import RunFolder
from abfcert.schema import load_candidate

pytestmark = [pytest.mark.learn, pytest.mark.slow]


@pytest.fixture(scope="module")
def policy(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], Path]:
    pre = presets.toy(seed=1)
    block, log = train_policy(pre.policy, pre.instance, show_progress=False)
    assert log["history"] and log["best_step"] % pre.policy.eval_every == 0
    path = tmp_path_factory.mktemp("policy") / "policy.json"
    save_policy(path, block, log, "test")
    return block, path


def test_toy_pipeline_end_to_end_and_resume(
    policy: tuple[dict[str, Any], Path], tmp_path: Path
) -> None:
    block, _ = policy
    pre = presets.toy(seed=1)
    run = RunFolder(tmp_path / "run")
    res = run_barrier(pre.barrier, block, run, instance=pre.instance, show_progress=False)
    cand = load_candidate(res.data)
    assert cand.grid.cells == [30, 30, 8] and cand.controller.kind == "mlp"
    assert cand.samples.safe_holdout is not None and cand.samples.safe_holdout.points
    assert len(cand.barrier.layers) == 2 and cand.barrier.layers[0].activation == "tanh"
    logged = run.rounds()
    assert [e["round"] for e in logged] == list(range(len(res.rounds)))
    for e in logged:
        assert {"wall_seconds", "epsilon", "per_class", "uncertified", "boundary"} <= set(e)
        load_candidate(run.round_candidate(e["round"]).read_bytes())
    assert res.final is not None and res.final.predicate.settings.depth == pre.barrier.final_depth
    assert cand.claims.verdict == res.final.predicate.verdict.klass
    assert set(res.stage_seconds) >= {"sampling", "first_training", "rounds", "final_check"}
    # resume continues the same run with the next round
    more = run_barrier(
        replace(pre.barrier, max_rounds=len(logged), patience=99),
        block,
        run,
        instance=pre.instance,
        resume=True,
        final_check=False,
        show_progress=False,
    )
    assert [e["round"] for e in run.rounds()] == list(range(len(logged) + 1))
    assert more.rounds[-1]["round"] == len(logged)


def test_cli_barrier_and_all_in_one(policy: tuple[dict[str, Any], Path], tmp_path: Path) -> None:
    _, path = policy
    out = tmp_path / "candidate.json"
    r = CliRunner().invoke(
        cli,
        [
            "train",
            "barrier",
            "--system",
            "kinematic",
            "--policy",
            str(path),
            "-o",
            str(out),
            "--toy",
            "--run-dir",
            str(tmp_path / "r1"),
            "--workers",
            "1",
            "--no-final-check",
        ],
    )
    assert r.exit_code == 0, r.output
    load_candidate(out.read_bytes())
    doc = json.loads(out.read_text())
    assert doc["provenance"]["command"].startswith("abfcert train barrier")
    bad = CliRunner().invoke(
        cli,
        [
            "train",
            "barrier",
            "--system",
            "kinematic",
            "--policy",
            str(out.with_name("nope.json")),
            "-o",
            str(out),
        ],
    )
    assert bad.exit_code == 2


def test_cli_all_in_one(tmp_path: Path) -> None:
    out = tmp_path / "c.json"
    args = ["train", "--system", "kinematic", "-o", str(out), "--toy", "--seed", "1"]
    r = CliRunner().invoke(cli, [*args, "--run-dir", str(tmp_path / "run"), "--workers", "1"])
    assert r.exit_code == 0, r.output
    cand = load_candidate(out.read_bytes())
    assert cand.claims.verdict in ("barrier", "almost-barrier", "rejected")
    policy = json.loads(out.with_suffix(".policy.json").read_text())
    assert policy["controller"] == json.loads(out.read_text())["controller"]


def test_cli_refuses_unknown_system_in_one_line() -> None:
    r = CliRunner().invoke(cli, ["train", "--system", "torcs", "-o", "x.json"])
    assert r.exit_code == 2 and "Traceback" not in r.output


def test_cli_barrier_for_the_deployed_loop(
    policy: tuple[dict[str, Any], Path], tmp_path: Path
) -> None:
    """--hold/--precision: the candidate declares the held float32 loop, so every round's
    check and the final one certify that loop; a float64-only policy is refused up front."""
    _, path = policy
    out = tmp_path / "deployed.json"
    args = ["train", "barrier", "--system", "kinematic", "--toy", "--workers", "1"]
    r = CliRunner().invoke(
        cli,
        [
            *args,
            "--policy",
            str(path),
            "-o",
            str(out),
            "--run-dir",
            str(tmp_path / "r"),
            "--rounds",
            "1",
            "--hold",
            "0.01",
            "--precision",
            "float32",
        ],
    )
    assert r.exit_code == 0, r.output
    cand = load_candidate(out.read_bytes())
    assert cand.loop.kind == "zero_order_hold" and cand.loop.dt == 0.01
    assert cand.controller.precision == "float32"
    rounds = RunFolder(tmp_path / "r").rounds()
    first = load_candidate(
        RunFolder(tmp_path / "r").round_candidate(rounds[0]["round"]).read_bytes()
    )
    assert first.loop.kind == "zero_order_hold"  # the rounds were checked on the held loop

    odd = json.loads(path.read_text())
    odd["controller"]["layers"][0]["bias"][0] = 0.1  # not a binary32 number
    bad_policy = tmp_path / "float64.json"
    bad_policy.write_text(json.dumps(odd))
    bad = CliRunner().invoke(
        cli,
        [
            *args,
            "--policy",
            str(bad_policy),
            "-o",
            str(tmp_path / "x.json"),
            "--precision",
            "float32",
        ],
    )
    assert bad.exit_code == 2 and "layers[0].bias are not all binary32" in bad.output
    assert not (tmp_path / "x.json").exists()
