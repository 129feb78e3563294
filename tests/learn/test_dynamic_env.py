"""The dynamic environment: gymnasium's checker, the model's own equations, the observed
curvature, termination on v_x, and RK4's stability for the lateral modes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

gym = pytest.importorskip("gymnasium")

from abfcert.learn.dynamics import rk4_scalar, scalar_rhs  # noqa: E402
from abfcert.learn.env import DYNAMIC_ENV_ID, DynamicPathTrackingEnv  # noqa: E402
from abfcert.learn.instance import DYNAMIC  # noqa: E402
from abfcert.learn.stability import lateral_eigenvalues, rk4_amplification  # noqa: E402
from abfcert.systems.models import dynamic_bicycle  # noqa: E402
from abfcert.systems.simulate import rhs, rk4_step  # noqa: E402

pytestmark = pytest.mark.learn


@pytest.mark.filterwarnings("ignore:.*symmetric and normalized space")
def test_env_passes_gymnasium_checker() -> None:
    from gymnasium.utils.env_checker import check_env

    env = gym.make(DYNAMIC_ENV_ID)
    check_env(env.unwrapped, skip_render_check=True)


def test_the_env_steps_the_built_in_dynamic_model() -> None:
    assert DYNAMIC.model().equations == dynamic_bicycle().equations
    assert dict(DYNAMIC.parameters) == dynamic_bicycle().parameters


@settings(max_examples=40, deadline=None)
@given(
    st.floats(-2.9, 2.9),
    st.floats(-0.99, 0.99),
    st.floats(6.1, 13.9),
    st.floats(-1.0, 1.0),
    st.floats(-0.5, 0.5),
    st.floats(-3, 3),
    st.floats(-0.5, 0.5),
    st.floats(-0.02, 0.02),
)
def test_scalar_rhs_is_the_models_equations(
    d: float, th: float, vx: float, vy: float, r: float, a: float, dl: float, k: float
) -> None:
    m = DYNAMIC.model()
    x, u, w = [d, th, vx, vy, r], [a, dl], [k]
    ref = rhs(m)(np.array([x]), np.array([u]), np.array([w]))[0]
    assert np.allclose(scalar_rhs(m)(x, u, w), ref, rtol=1e-12, atol=1e-12)
    step = rk4_scalar(scalar_rhs(m), x, u, w, 0.01)
    ref_step = rk4_step(rhs(m), np.array([x]), np.array([u]), np.array([w]), 0.01)[0]
    assert np.allclose(step, ref_step, rtol=1e-12, atol=1e-12)


def test_step_clips_holds_curvature_and_observes_the_next_one() -> None:
    env = DynamicPathTrackingEnv()
    x0 = [0.5, 0.1, 10.5, 0.1, -0.05]
    obs, info = env.reset(seed=1, options={"state": x0, "kappa": 0.015})
    assert np.allclose(obs, [0.5, 0.1, 0.5, 0.1, -0.05, 0.015], atol=1e-6)
    assert info["kappa"] == 0.015
    obs, _, term, trunc, info = env.step(np.array([9.0, -2.0], dtype=np.float32))
    ref = rk4_step(
        rhs(DYNAMIC.model()), np.array([x0]), np.array([[3.0, -0.5]]), np.array([[0.015]]), 0.01
    )[0]
    assert np.array_equal(info["state"], ref)
    assert np.allclose(obs[:5], [ref[0], ref[1], ref[2] - 10.0, ref[3], ref[4]], atol=1e-6)
    assert obs[5] == np.float32(0.015) and not term and not trunc


def test_observed_curvature_is_the_one_the_next_step_uses() -> None:
    env = DynamicPathTrackingEnv()
    obs, _ = env.reset(seed=5)
    for _ in range(400):
        seen = float(obs[5])
        obs, _, term, trunc, info = env.step(np.zeros(2, dtype=np.float32))
        assert info["kappa"] == pytest.approx(seen, abs=1e-9)  # float32 observation
        assert DYNAMIC.kappa[0] <= info["kappa"] <= DYNAMIC.kappa[1]
        if term or trunc:
            obs, _ = env.reset()


@pytest.mark.parametrize("v_x", [5.99, 14.01])
def test_terminates_when_the_speed_leaves_its_interval(v_x: float) -> None:
    env = DynamicPathTrackingEnv()
    env.reset(seed=0, options={"state": [0.0, 0.0, v_x, 0.0, 0.0], "kappa": 0.0})
    _, r, term, _, _ = env.step(np.zeros(2, dtype=np.float32))
    assert term and r < -50


def test_rk4_is_stable_for_the_lateral_modes_over_the_speed_range() -> None:
    for v in np.linspace(6.0, 14.0, 17):
        lam = lateral_eigenvalues(DYNAMIC, float(v))
        assert np.all(lam.real < 0)
        # |R(λΔt)| < 1 with a wide margin: |λΔt| ≤ 0.043 against RK4's real limit 2.785
        assert np.all(rk4_amplification(lam * DYNAMIC.dt) < 0.99)
        assert np.max(np.abs(lam)) * DYNAMIC.dt < 0.05
    # the linear-tyre formula for a symmetric car, at 6 m/s
    lam = np.sort(lateral_eigenvalues(DYNAMIC, 6.0).real)
    assert lam == pytest.approx(sorted([-4e4 / (1600 * 6), -2 * 2.175**2 * 2e4 / (7500 * 6)]))
