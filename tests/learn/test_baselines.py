"""Stanley and linear MPC baselines: hand-computed actions, saturation, convergence, the
analytic block the checker compiles agreeing with the numpy law, MPC's first input = LQR."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from abfcert.learn.instance import DYNAMIC, KINEMATIC
from abfcert.learn.rollouts import rollout
from abfcert.learn.stanley import Stanley, StanleyGains, stanley_block

pytestmark = pytest.mark.learn
ROOT = Path(__file__).resolve().parents[2]


def test_stanley_hand_values() -> None:
    law = Stanley(KINEMATIC)
    x = np.array([[0.0, 0.0, 30.0], [1.0, 0.0, 30.0], [0.5, 0.1, 28.0]])
    u = law(x, np.array([0.0, 0.0, 0.005]))
    # δ = −atan(1·1/(1 + 30)) = −0.0322469...
    assert u[1, 1] == pytest.approx(-0.03224688243525392, abs=1e-15)
    assert u[0] == pytest.approx([0.0, 0.0], abs=0.0)
    # d_f = 0.5 + 2.9 sin 0.1 = 0.78951..., δ = atan(0.0145) − 0.1 − atan(d_f / 29), a = 2
    d_f = 0.5 + 2.9 * math.sin(0.1)
    want = math.atan(0.0145) - 0.1 - math.atan(d_f / 29.0)
    assert u[2] == pytest.approx([2.0, want], abs=1e-15)
    assert want == pytest.approx(-0.112719, abs=1e-6)
    no_ff = Stanley(KINEMATIC, StanleyGains(feedforward=False))(x[2:], np.array([0.005]))
    assert no_ff[0, 1] == pytest.approx(want - math.atan(0.0145), abs=1e-15)


def test_stanley_saturates() -> None:
    u = Stanley(KINEMATIC)(np.array([[2.0, 0.9, 36.0], [-2.0, -0.9, 24.0]]), np.zeros(2))
    assert u.tolist() == [[-3.0, -0.5], [3.0, 0.5]]


@pytest.mark.parametrize("instance", [KINEMATIC, DYNAMIC], ids=["kinematic", "dynamic"])
def test_stanley_converges_on_a_straight_path(instance) -> None:  # type: ignore[no-untyped-def]
    x0 = np.zeros((1, instance.n_states))
    x0[0, 0] = 1.0
    x0[0, instance.speed_column] = instance.target_speed + 1.0
    r = rollout(instance, Stanley(instance), x0, 1500)  # κ = 0, 15 s
    end = r.states[-1, 0]
    assert not r.failed[0]
    assert abs(end[0]) < 1e-3 and abs(end[1]) < 1e-3
    assert abs(end[instance.speed_column] - instance.target_speed) < 1e-3


@pytest.mark.parametrize("feedforward", [True, False])
def test_stanley_block_is_the_numpy_law(feedforward: bool) -> None:
    """The checker's compiled analytic law (saturated as the checker saturates) = the policy."""
    from abfcert.check.problem import compile_candidate
    from abfcert.schema import load_candidate

    doc = json.loads((ROOT / "certificates/kinematic/candidate.json").read_text())
    gains = StanleyGains(k=1.5, k_soft=2.0, k_v=0.7, feedforward=feedforward)
    doc["controller"] = stanley_block(KINEMATIC, gains)
    problem = compile_candidate(load_candidate(json.dumps(doc).encode()))
    rng = np.random.default_rng(3)
    x = rng.uniform(KINEMATIC.lo, KINEMATIC.hi, size=(200, 3))
    k = rng.uniform(*KINEMATIC.kappa, size=200)
    got = np.clip(
        problem.policy.points(np.column_stack([x, k])), problem.control_lo, problem.control_hi
    )
    np.testing.assert_allclose(got, Stanley(KINEMATIC, gains)(x, k), rtol=0, atol=1e-14)


def test_mpc_linearisation_kinematic_by_hand() -> None:
    from abfcert.learn.mpc import linearise

    lin = linearise(KINEMATIC, 0.05)
    assert lin.u_ss == pytest.approx([0.0, 2.9], abs=1e-6)  # δ_ss = L κ
    assert lin.z_ss == pytest.approx([0.0, 0.0, 0.0], abs=1e-9)
    # ḋ = 30 θ, θ̇ = (30/2.9) δ − 30 κ, v̇ = a: A_d = [[1, 1.5, 0], [0, 1, 0], [0, 0, 1]]
    assert lin.a == pytest.approx(np.array([[1, 1.5, 0], [0, 1, 0], [0, 0, 1.0]]), abs=1e-6)
    b_theta = 30.0 / 2.9 * 0.05
    assert lin.b[:, 1] == pytest.approx([30 * b_theta * 0.05 / 2, b_theta, 0.0], abs=1e-6)


@pytest.mark.parametrize("backend", ["osqp", "cvxpy"])
@pytest.mark.parametrize("instance", [KINEMATIC, DYNAMIC], ids=["kinematic", "dynamic"])
def test_mpc_first_input_is_lqr_when_no_bound_is_active(instance, backend) -> None:  # type: ignore[no-untyped-def]
    from abfcert.learn.mpc import MPC, MPCConfig, lqr_gain

    cfg = MPCConfig(horizon=10, eps=1e-9, backend=backend)
    mpc = MPC(instance, cfg)
    x = np.zeros(instance.n_states)
    x[0], x[1] = 0.02, -0.01
    x[instance.speed_column] = instance.target_speed + 0.1
    u = mpc.first_input(x, 0.0)
    k = lqr_gain(instance, cfg)
    want = -k @ (x - mpc.lin.x_ref)
    assert np.all(np.abs(want) < instance.action_high * 0.5)  # no bound is active
    np.testing.assert_allclose(u, want, atol=1e-5)


def _box_qp_reference(mpc, x: np.ndarray, kappa: float) -> np.ndarray:  # type: ignore[no-untyped-def]
    """The QP's first input by an exact active-set method (scipy's BVLS) on the condensed
    problem written as a bounded least-squares one: with H = LLᵀ, Wᵀ H W + 2 gᵀW =
    ‖Lᵀ W + L⁻¹ g‖² − const."""
    import scipy.optimize

    from abfcert.learn.mpc import condensed, weights

    qm, rm, pm = weights(mpc.instance, mpc.cfg)
    h, f = condensed(mpc.lin, qm, rm, pm, mpc.cfg.horizon)
    chol = np.linalg.cholesky(h)
    g = f @ (x - mpc.lin.x_ref - mpc.lin.z_ss * kappa)
    shift = np.tile(mpc.lin.u_ss, mpc.cfg.horizon) * kappa
    lo = np.tile(mpc.instance.action_low, mpc.cfg.horizon) - shift
    hi = np.tile(mpc.instance.action_high, mpc.cfg.horizon) - shift
    sol = scipy.optimize.lsq_linear(
        chol.T, -np.linalg.solve(chol, g), bounds=(lo, hi), method="bvls", tol=1e-14
    )
    u = sol.x[:2] + mpc.lin.u_ss * kappa
    return np.clip(u, mpc.instance.action_low, mpc.instance.action_high)  # type: ignore[no-any-return]


@pytest.mark.parametrize(
    ("backend", "atol"), [("osqp", 1e-9), ("cvxpy", 5e-3)], ids=["condensed", "cvxpy"]
)
@pytest.mark.parametrize("instance", [KINEMATIC, DYNAMIC], ids=["kinematic", "dynamic"])
def test_mpc_solves_the_qp_with_active_bounds(instance, backend, atol) -> None:  # type: ignore[no-untyped-def]
    """Both backends against an exact active-set solution of the same QP, at states where the
    actuator bounds bind (the condensed one is polished to the exact active set; cvxpy's
    answer is OSQP's unpolished 1e-6-tolerance one)."""
    from abfcert.learn.mpc import MPC, MPCConfig

    mpc = MPC(instance, MPCConfig(backend=backend))
    rng = np.random.default_rng(7)
    lo = np.array([*instance.lo, 9.0, -0.5, -0.3])[: instance.n_states]
    hi = np.array([*instance.hi, 11.0, 0.5, 0.3])[: instance.n_states]
    if instance.n_states == 3:
        lo[2], hi[2] = 25.0, 35.0
    active = 0
    for _ in range(25):
        x, kappa = rng.uniform(lo, hi), float(rng.uniform(-0.02, 0.02))
        want = _box_qp_reference(mpc, x, kappa)
        active += bool(np.any(np.isclose(np.abs(want), instance.action_high)))
        np.testing.assert_allclose(mpc.first_input(x, kappa), want, rtol=0, atol=atol)
    assert active >= 5 and mpc.failures == 0


def test_mpc_saturates_and_follows_the_arc() -> None:
    from abfcert.learn.mpc import MPC

    mpc = MPC(KINEMATIC)
    u = mpc(np.array([[2.4, 0.8, 35.0], [0.0, 0.0, 30.0]]), np.array([0.0, 0.01]))
    assert u[0].tolist() == [-3.0, -0.5]
    assert u[1] == pytest.approx([0.0, 0.029], abs=1e-5)  # on the path: the arc's δ = L κ
    assert len(mpc.solve_seconds) == 2 and mpc.failures == 0


def test_analytic_policy_file_drives_the_pipeline_policy(tmp_path: Path) -> None:
    """``abfcert train stanley`` writes a policy file whose block the barrier pipeline's
    ``controller()`` evaluates exactly as the Stanley policy (through the checker's parser)."""
    from click.testing import CliRunner

    from abfcert.cli.main import cli
    from abfcert.learn.policy import controller, load_policy

    out = tmp_path / "stanley.json"
    res = CliRunner().invoke(
        cli, ["train", "stanley", "--system", "dynamic", "--k", "0.8", "-o", str(out)]
    )
    assert res.exit_code == 0, res.output
    pol = controller(load_policy(out), DYNAMIC)
    rng = np.random.default_rng(0)
    lo = [*DYNAMIC.state_lo[:3].tolist(), -1.0, -1.0]
    hi = [*DYNAMIC.state_hi[:3].tolist(), 1.0, 1.0]
    x = rng.uniform(lo, hi, (100, 5))
    k = rng.uniform(*DYNAMIC.kappa, size=100)
    want = Stanley(DYNAMIC, StanleyGains(k=0.8))(x, k)
    np.testing.assert_allclose(pol(x, k), want, rtol=0, atol=1e-14)
