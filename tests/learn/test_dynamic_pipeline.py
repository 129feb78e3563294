"""The dynamic row's pipeline at toy sizes: partial observation (barrier over (d_e, θ_e),
hidden (v_x, v_y, r)), nearest-neighbour synthesis, the sampled-mode loop, the hidden box
and both final checks; the worst case over H as training targets; the CLI."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("sklearn")

from click.testing import CliRunner

from abfcert.cli.main import cli
from abfcert.learn import presets
from abfcert.learn.adversarial import BarrierRun, observed_successors, run_barrier
from abfcert.learn.instance import DYNAMIC
from abfcert.learn.policy import controller, save_policy
from abfcert.learn.runfolder import RunFolder
from abfcert.schema import load_candidate

from .helpers import dynamic_linear_controller

pytestmark = [pytest.mark.learn, pytest.mark.slow]


@pytest.fixture(scope="module")
def toy_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[BarrierRun, RunFolder]:
    pre = presets.toy(seed=1, system="dynamic")
    run = RunFolder(tmp_path_factory.mktemp("dyn") / "run")
    # the full row's levers on the estimate: settled recorded states, the Lie term on a band
    cfg = replace(pre.barrier, synthesis_skip=20, lie_band=3000, lie_band_width=0.05)
    res = run_barrier(
        cfg,
        dynamic_linear_controller(),
        run,
        instance=pre.instance,
        show_progress=False,
        name="dynamic-toy",
    )
    return res, run


def test_candidate_is_over_the_observed_errors_with_a_hidden_box(
    toy_run: tuple[BarrierRun, RunFolder],
) -> None:
    res, run = toy_run
    cand = load_candidate(res.data)
    assert cand.domain.dims == ["d_e", "theta_e"] and cand.grid.cells == [40, 40]
    assert cand.system.model == "dynamic_bicycle" and cand.system.states == list(DYNAMIC.states)
    assert cand.hidden is not None and cand.hidden.dims == ["v_x", "v_y", "r"]
    assert 6.0 <= cand.hidden.lo[0] < cand.hidden.hi[0] <= 14.0  # v_x away from the pole
    assert [m.source for m in cand.controller.inputs][-1] == "kappa"
    assert cand.mode.kind == "interval" and cand.mode.sampled is not None
    # the preset's per-component constants reach the candidate (and so its sampled check)
    assert cand.mode.sampled.accel_bound_per_dim == [12.0, 4.5]
    assert cand.mode.sampled.second_order_bound_per_dim == [15.0, 0.35]
    fs = cand.samples.full_states
    assert fs is not None and fs.dims == list(DYNAMIC.states) and fs.points
    # recorded states only: every one is a state of the run's recorded set
    rec = run.load_arrays("data.npz")["recorded"]
    assert {tuple(p) for p in fs.points} <= {tuple(r) for r in rec}
    assert cand.samples.safe_holdout is not None
    assert cand.samples.safe_holdout.dims == ["d_e", "theta_e"]


def test_rounds_log_the_hidden_box_and_both_final_checks_ran(
    toy_run: tuple[BarrierRun, RunFolder],
) -> None:
    res, run = toy_run
    for e in run.rounds():
        assert e["loop_check"] == "sampled" and len(e["hidden_box"]["lo"]) == 3
        assert e["loss"]["band_lie"] >= 0.0  # the band's Lie term was trained
    assert res.final_sampled is not None and res.final is not None
    s, i = res.final_sampled.predicate, res.final.predicate
    assert s.settings.mode == "sampled" and s.verdict.evidence == "estimated"
    assert s.sampled is not None and s.sampled.queried_cells > 0
    assert s.sampled.constants["second_order_bound_per_dim[theta_e]"] == 0.35
    assert i.settings.mode == "interval" and i.hidden.applies
    assert i.verdict.evidence in ("proved", "conditional")
    assert {"final_sampled_check", "final_check"} <= set(res.stage_seconds)
    doc = json.loads(res.data)
    assert "sampled-mode estimate" in doc["claims"]["notes"]


def test_synthesized_successors_and_the_worst_case_over_h() -> None:
    pol = controller(dynamic_linear_controller(), DYNAMIC)
    x = np.array([[0.5, 0.1, 10.0, 0.05, -0.02], [-1.0, -0.2, 9.5, -0.1, 0.05]])
    one = observed_successors(DYNAMIC, pol, x)
    assert one.shape == (2, 2, 2)
    box = ((9.0, -0.3, -0.2), (11.0, 0.3, 0.2))
    worst = observed_successors(DYNAMIC, pol, x, box)
    assert worst.shape == (2, 16, 2)
    # successor 2j + i: vertex j of H (bit b of j: hidden state b at its upper end), κ end i
    k = 7 * 2 + 1  # the vertex (11, 0.3, 0.2), κ_max
    x7 = x.copy()
    x7[:, 2:] = [11.0, 0.3, 0.2]
    assert np.allclose(worst[:, k], observed_successors(DYNAMIC, pol, x7)[:, 1])
    # at θ_e > 0, d_e grows fastest from the vertices with v_x and v_y high
    # (ḋ_e = v_x sin θ_e + v_y cos θ_e): vertices 3 and 7
    assert worst[0, :, 0].max() == worst[0, [6, 7, 14, 15], 0].max()


def test_training_against_the_worst_case_over_h(tmp_path: Path) -> None:
    pre = presets.toy(seed=2, system="dynamic")
    cfg = replace(
        pre.barrier,
        max_rounds=1,
        loop_check="interval",
        lie_over_hidden=((9.0, -0.4, -0.3), (11.0, 0.4, 0.3)),
    )
    res = run_barrier(
        cfg,
        dynamic_linear_controller(),
        RunFolder(tmp_path / "r"),
        instance=pre.instance,
        final_check=False,
        show_progress=False,
    )
    cand = load_candidate(res.data)
    assert cand.hidden is not None and cand.hidden.lo == [9.0, -0.4, -0.3]
    assert res.rounds[0]["loop_check"] == "interval"
    arr = RunFolder(tmp_path / "r").load_arrays("data.npz")
    assert arr["successors"].shape[1:] == (16, 2)


def _policy_file(tmp: Path, block: dict[str, Any]) -> Path:
    path = tmp / "policy.json"
    save_policy(path, block, {"note": "hand-made linear law"}, "test")
    return path


def test_cli_barrier_for_the_dynamic_system(tmp_path: Path) -> None:
    out = tmp_path / "c.json"
    args = ["train", "barrier", "--system", "dynamic", "--toy", "--workers", "1"]
    args += ["--policy", str(_policy_file(tmp_path, dynamic_linear_controller()))]
    args += ["-o", str(out), "--run-dir", str(tmp_path / "run"), "--rounds", "1"]
    r = CliRunner().invoke(cli, args)
    assert r.exit_code == 0, r.output
    cand = load_candidate(out.read_bytes())
    assert cand.name == "dynamic-sac-barrier" and cand.hidden is not None
    assert json.loads(out.read_text())["provenance"]["command"].startswith(
        "abfcert train barrier --system dynamic"
    )


def test_cli_all_in_one_for_the_dynamic_system(tmp_path: Path) -> None:
    out = tmp_path / "c.json"
    args = ["train", "--system", "dynamic", "-o", str(out), "--toy", "--workers", "1"]
    r = CliRunner().invoke(cli, [*args, "--run-dir", str(tmp_path / "run")])
    assert r.exit_code == 0, r.output
    cand = load_candidate(out.read_bytes())
    assert cand.hidden is not None and cand.samples.trajectories
    assert "sampled-mode estimate" in r.output and "hidden box H" in r.output
    policy = json.loads(out.with_suffix(".policy.json").read_text())
    assert policy["training"]["env"]["id"] == "abfcert/DynamicPathTracking-v0"


def test_the_full_preset_survives_its_run_folder_record() -> None:
    """A resumed run reads its configuration back from JSON: per-dimension constants come
    back as the tuples they were (a list would make the config unequal and unhashable)."""
    from abfcert.learn import presets
    from abfcert.learn.adversarial import BarrierConfig

    cfg = presets.full(0, 2, "dynamic").barrier
    back = BarrierConfig.from_json(json.loads(json.dumps(cfg.to_json())))
    assert back == cfg
    assert dict(back.sampled_constants)["accel_bound_per_dim"] == (12.0, 4.5)


@pytest.mark.parametrize("system", ["kinematic", "dynamic"])
def test_the_default_policy_seed_is_the_shipped_policys(system: str) -> None:
    """`abfcert train` with no --policy-seed retrains the shipped policy: the seed its file
    records is the preset's."""
    from abfcert.learn.presets import POLICY_SEED

    root = Path(__file__).resolve().parents[2]
    command = json.loads((root / "certificates" / system / "policy.json").read_text())["command"]
    assert f"--seed {POLICY_SEED[system]} " in f"{command} "
