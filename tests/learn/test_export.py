"""The exported controller is SB3's deterministic SAC actor, as the checker evaluates it."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

torch = pytest.importorskip("torch")
sb3 = pytest.importorskip("stable_baselines3")

from abfcert.learn import candidate as cbuild  # noqa: E402
from abfcert.learn.barrier import make_net  # noqa: E402
from abfcert.learn.env import KinematicPathTrackingEnv  # noqa: E402
from abfcert.learn.export import barrier_block, controller_block, sb3_actions_float64  # noqa: E402
from abfcert.learn.instance import KINEMATIC  # noqa: E402
from abfcert.learn.policy import controller  # noqa: E402

pytestmark = pytest.mark.learn


@pytest.fixture(scope="module")
def model() -> Any:
    torch.set_num_threads(1)
    m = sb3.SAC(
        "MlpPolicy",
        KinematicPathTrackingEnv(),
        seed=3,
        policy_kwargs={"net_arch": [128, 128], "activation_fn": torch.nn.ReLU},
        device="cpu",
    )
    with torch.no_grad():  # spread the outputs so squashing is exercised but not saturated
        m.policy.actor.mu.weight.mul_(8.0)
    return m


def states(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(KINEMATIC.lo, KINEMATIC.hi, size=(n, 3))


def checker_actions(cand: dict[str, Any], x: np.ndarray) -> np.ndarray:
    """The checker's own float64 evaluation of the controller, saturated to U."""
    from abfcert.check.problem import compile_candidate
    from abfcert.schema import load_candidate

    p = compile_candidate(load_candidate(cbuild.to_bytes(cand)))
    var = np.zeros((x.shape[0], len(p.variables)))
    var[:, list(p.dim_columns)] = x
    return np.clip(p.policy.points(var), p.control_lo, p.control_hi)  # type: ignore[no-any-return]


def test_checker_evaluation_matches_sb3_actor_in_float64(model: Any) -> None:
    block = controller_block(model, 30.0)
    net = make_net(KINEMATIC.lo, KINEMATIC.hi, hidden=8)
    cand = cbuild.build(KINEMATIC, block, barrier_block(net))
    x = states(3000)
    ref = sb3_actions_float64(model, x, 30.0)
    got = checker_actions(cand, x)
    assert np.max(np.abs(got - ref)) <= 1e-9
    assert np.max(np.abs(controller(block)(x) - ref)) <= 1e-9
    # neither saturated nor constant: every layer and the squashing are exercised
    assert (
        np.mean(np.abs(ref / KINEMATIC.action_high) < 0.95) > 0.3 and ref.std(axis=0).min() > 0.05
    )


def test_sb3_predict_agrees_up_to_float32(model: Any) -> None:
    x = states(200, seed=1)
    obs = (x - [0.0, 0.0, 30.0]).astype(np.float32)
    pred, _ = model.predict(obs, deterministic=True)
    assert np.max(np.abs(pred - sb3_actions_float64(model, x, 30.0))) < 1e-4


def test_weights_are_exact_float64_casts(model: Any) -> None:
    block = controller_block(model, 30.0)
    w = model.policy.actor.latent_pi[0].weight.detach().numpy()
    assert np.array_equal(np.array(block["layers"][0]["weights"]), w.astype(np.float64))
    assert [layer["activation"] for layer in block["layers"]] == ["relu", "relu", "identity"]


def test_barrier_export_is_the_torch_network() -> None:
    net = make_net(KINEMATIC.lo, KINEMATIC.hi, hidden=16, seed=2)
    from abfcert.learn.quickcheck import barrier_screen

    x = states(500, seed=2)
    b, _ = barrier_screen(barrier_block(net), x)
    with torch.no_grad():
        ref = net(torch.tensor(x, dtype=torch.float64).float()).double().numpy()
    assert np.max(np.abs(b - ref)) < 1e-5


def test_dynamic_controller_reads_the_hidden_states_and_the_curvature_exactly() -> None:
    """The dynamic policy's block (inputs d_e, θ_e, v_x − 10, v_y, r, κ) is SB3's actor as the
    checker evaluates it, κ read from the disturbance column."""
    from abfcert.learn.env import DynamicPathTrackingEnv
    from abfcert.learn.instance import DYNAMIC

    torch.set_num_threads(1)
    m = sb3.SAC(
        "MlpPolicy",
        DynamicPathTrackingEnv(),
        seed=4,
        policy_kwargs={"net_arch": [128, 128], "activation_fn": torch.nn.ReLU},
        device="cpu",
    )
    with torch.no_grad():
        m.policy.actor.mu.weight.mul_(8.0)
    block = controller_block(m, 10.0, DYNAMIC)
    assert [i["source"] for i in block["inputs"]] == list(DYNAMIC.policy_inputs)
    net = make_net(DYNAMIC.lo, DYNAMIC.hi, hidden=8)
    cand = cbuild.build(
        DYNAMIC, block, barrier_block(net, DYNAMIC.dims), hidden=([6.0, -1, -1], [14.0, 1, 1])
    )
    rng = np.random.default_rng(5)
    x = rng.uniform([-3, -1, 6, -1, -1], [3, 1, 14, 1, 1], size=(3000, 5))
    k = rng.uniform(-0.02, 0.02, size=3000)
    ref = sb3_actions_float64(m, x, 10.0, k, DYNAMIC)

    from abfcert.check.problem import compile_candidate
    from abfcert.schema import load_candidate

    p = compile_candidate(load_candidate(cbuild.to_bytes(cand)))
    var = np.zeros((x.shape[0], len(p.variables)))
    var[:, : len(p.states)] = x
    var[:, p.disturbance_columns[0]] = k
    got = np.clip(p.policy.points(var), p.control_lo, p.control_hi)
    assert np.max(np.abs(got - ref)) <= 1e-9
    assert np.max(np.abs(controller(block, DYNAMIC)(x, k[:, None]) - ref)) <= 1e-9
    assert ref.std(axis=0).min() > 0.05
    obs = np.concatenate([x - [0, 0, 10.0, 0, 0], k[:, None]], axis=1).astype(np.float32)
    pred, _ = m.predict(obs[:200], deterministic=True)
    assert np.max(np.abs(pred - ref[:200])) < 1e-4
