"""PPO (issue 16): the exported controller is SB3's deterministic action, the evaluation's
return is the env's, and a guided run at toy size works end to end from the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from abfcert.learn.env import KinematicPathTrackingEnv
from abfcert.learn.instance import KINEMATIC
from abfcert.learn.policy import controller
from abfcert.learn.ppo import (
    EvalSet,
    PPOConfig,
    controller_block,
    episode_returns,
    make_env,
    make_ppo,
)
from abfcert.learn.tracks import Tracks

pytestmark = pytest.mark.learn


@pytest.fixture(scope="module")
def model() -> object:
    cfg = PPOConfig(n_steps=64, batch_size=32, n_epochs=1)
    env, _ = make_env(cfg, KINEMATIC)
    m = make_ppo(env, cfg)
    m.learn(total_timesteps=64)  # weights moved off their initialisation
    import torch

    with torch.no_grad():  # large enough outputs that SB3's clip to [-1, 1] is exercised
        m.policy.action_net.weight.mul_(200.0)
    return m


def test_export_is_sb3_deterministic_action_rescaled(model: object) -> None:
    rng = np.random.default_rng(0)
    x = rng.uniform(KINEMATIC.lo, KINEMATIC.hi, size=(300, 3))
    obs = (x - [0.0, 0.0, KINEMATIC.target_speed]).astype(np.float32)
    a, _ = model.predict(obs, deterministic=True)  # type: ignore[attr-defined]
    lo, hi = KINEMATIC.action_low, KINEMATIC.action_high
    ref = lo + (np.clip(a, -1, 1) + 1.0) * 0.5 * (hi - lo)
    got = controller(controller_block(model, KINEMATIC), KINEMATIC)(x, np.zeros((300, 1)))
    assert np.allclose(got, ref, rtol=0, atol=1e-5)
    assert (np.abs(a) == 1).any()  # SB3 clipped some: the clip is exercised


def test_block_is_a_valid_candidate_controller(model: object) -> None:
    from abfcert.schema.candidate import MLPController

    MLPController.model_validate(controller_block(model, KINEMATIC))


def test_evaluation_return_is_the_envs(model: object) -> None:
    """The vectorised return equals stepping the env with the exported controller (constant
    κ per episode, so both see the same track)."""
    block = controller_block(model, KINEMATIC)
    x0 = np.array([[0.3, 0.05, 29.0], [-1.2, 0.25, 33.0], [2.2, 0.3, 35.0]])
    k = np.array([0.004, -0.006, 0.0])
    ev = EvalSet(x0, Tracks(np.full((3, 1), np.inf), k[:, None]), 200)
    got, failed = episode_returns(block, KINEMATIC, ev)
    pol = controller(block, KINEMATIC)
    for i in range(3):
        env = KinematicPathTrackingEnv(max_steps=200)
        env.reset(options={"state": x0[i], "kappa": k[i]})
        total, crashed = 0.0, False
        for _ in range(200):
            u = pol(env.state[None], np.array([[k[i]]]))[0]
            _, r, term, trunc, _ = env.step(u.astype(np.float32))
            total += r
            if term or trunc:
                crashed = term
                break
        assert got[i] == pytest.approx(total, rel=1e-4, abs=1e-3)
        assert failed[i] == crashed


@pytest.mark.slow
@pytest.mark.parametrize("system", ["kinematic", "dynamic"])
def test_guided_ppo_end_to_end_from_the_cli(tmp_path: Path, system: str) -> None:
    """The dynamic row's guidance takes its cells from the sampled estimate (its own mode)."""
    from click.testing import CliRunner

    from abfcert.cli.main import cli

    out = tmp_path / "policy.json"
    args = ["train", "policy", "--system", system, "--algo", "ppo", "--guided", "--toy"]
    args += ["--guide-after", "1", "--refresh-every", "5", "--p-cells", "1", "-o", str(out)]
    args += ["--run-dir", str(tmp_path / "runs")]
    r = CliRunner().invoke(cli, args)
    assert r.exit_code == 0, r.output
    doc = json.loads(out.read_text())
    log = doc["training"]
    assert [e["update"] for e in log["guidance_events"]] == [1]
    ev = log["guidance_events"][0]
    assert ev["cells"] == ev["uncertified"] + ev["certified_near"] > 0
    assert log["starts"]["uncertified"] + log["starts"]["certified_near"] > 0
    assert [p["update"] for p in log["curve"]] == [0, 2, 4]
    assert "--algo ppo --guided" in doc["command"]
    assert len(doc["controller"]["inputs"]) == (3 if system == "kinematic" else 6)


def test_guided_flag_needs_ppo(tmp_path: Path) -> None:
    from click.testing import CliRunner

    from abfcert.cli.main import cli

    r = CliRunner().invoke(
        cli,
        ["train", "policy", "--system", "kinematic", "--guided", "-o", str(tmp_path / "p.json")],
    )
    assert r.exit_code != 0 and "--algo ppo" in r.output and "Traceback" not in r.output
