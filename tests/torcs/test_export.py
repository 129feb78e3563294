"""The exported JSON policy acts exactly like SB3's deterministic SAC actor."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
torch = pytest.importorskip("torch")
sb3 = pytest.importorskip("stable_baselines3")

from abfcert.torcs.export import export_actor, sb3_actions_float64  # noqa: E402
from abfcert.torcs.observe import OBSERVATION, observe  # noqa: E402
from abfcert.torcs.policy import load, save  # noqa: E402
from abfcert.torcs.protocol import STATE_FIELDS, S  # noqa: E402

pytestmark = pytest.mark.learn


class Spaces(gym.Env):  # type: ignore[misc]
    """Only the spaces of the TORCS env: SAC needs them to build its networks."""

    observation_space = gym.spaces.Box(-1e3, 1e3, (len(OBSERVATION),), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

    def reset(self, *, seed: int | None = None, options: Any = None) -> Any:
        super().reset(seed=seed)
        return np.zeros(len(OBSERVATION), np.float32), {}

    def step(self, action: Any) -> Any:
        return np.zeros(len(OBSERVATION), np.float32), 0.0, False, False, {}


@pytest.fixture(scope="module")
def model() -> Any:
    torch.set_num_threads(1)
    return sb3.SAC("MlpPolicy", Spaces(), seed=3, policy_kwargs={"net_arch": [128, 128]})


def random_signals(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    offsets = np.array([o for _, o, _ in OBSERVATION])
    scales = np.array([c for _, _, c in OBSERVATION])
    return offsets + scales * rng.normal(scale=2.0, size=(n, len(OBSERVATION)))


def test_json_matches_sb3_actor_in_float64(model: Any, tmp_path: Path) -> None:
    policy = export_actor(model)
    save(policy, tmp_path / "policy.json")
    reloaded = load(tmp_path / "policy.json")
    x = random_signals(2000)
    ref = sb3_actions_float64(model, x)
    assert np.max(np.abs(reloaded.act(x) - ref)) <= 1e-9
    # Neither saturated nor constant, so every layer and the squashing are exercised.
    assert np.mean(np.abs(ref) < 0.99) > 0.5 and np.std(ref) > 0.05


def test_json_matches_sb3_predict_in_float32(model: Any) -> None:
    policy = export_actor(model)
    x = random_signals(200, seed=1)
    obs = ((x - policy.offsets) / policy.scales).astype(np.float32)
    pred, _ = model.predict(obs, deterministic=True)
    assert np.max(np.abs(policy.act(x) - pred)) < 1e-5


def test_export_format(model: Any) -> None:
    doc = export_actor(model).to_json()
    assert set(doc) == {"kind", "inputs", "layers", "output", "controls"}
    assert doc["kind"] == "mlp" and doc["controls"] == ["steer", "accel"]
    assert [len(layer["bias"]) for layer in doc["layers"]] == [128, 128, 2]
    assert [layer["activation"] for layer in doc["layers"]] == ["relu", "relu", "identity"]
    assert doc["output"] == {"squash": "tanh", "low": [-1.0, -1.0], "high": [1.0, 1.0]}
    w = np.array(doc["layers"][0]["weights"])
    assert w.shape == (128, len(OBSERVATION))  # out x in, torch's Linear layout
    ref = model.policy.actor.latent_pi[0].weight.detach().numpy()
    assert np.array_equal(w, ref.astype(np.float64))  # float32 cast exactly
    json.dumps(doc, allow_nan=False)


def test_observation_is_the_json_input_map() -> None:
    state = np.random.default_rng(4).normal(size=len(STATE_FIELDS))
    raw = np.array([state[S[n]] for n, _, _ in OBSERVATION])
    offsets = np.array([o for _, o, _ in OBSERVATION])
    scales = np.array([c for _, _, c in OBSERVATION])
    assert np.array_equal(observe(state), (raw - offsets) / scales)
