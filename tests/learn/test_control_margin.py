"""The Lie term robust to the controls' bound (``control_margin``): the perturbed policies,
their successors, the setting's range and its record."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")

from abfcert.errors import InputError
from abfcert.learn.adversarial import BarrierConfig, observed_successors, perturbed_policies
from abfcert.learn.instance import DYNAMIC5
from abfcert.learn.overrides import apply_overrides
from abfcert.learn.policy import controller
from abfcert.learn.sampling import successors

from .helpers import dynamic_linear_controller

X = np.array([[0.5, 0.1, 10.0, 0.05, -0.02], [-1.0, -0.2, 9.5, -0.1, 0.05]])
K = np.zeros((2, 1))


def _pol():  # type: ignore[no-untyped-def]
    return controller(dynamic_linear_controller(), DYNAMIC5)


def test_no_margin_is_the_policy_alone() -> None:
    pol = _pol()
    assert perturbed_policies(DYNAMIC5, pol, 0.0) == [pol]


def test_corners_move_each_control_by_the_margin_and_saturate() -> None:
    pol = _pol()
    pols = perturbed_policies(DYNAMIC5, pol, 0.25)
    assert len(pols) == 1 + 2**DYNAMIC5.action_low.size
    low, high = DYNAMIC5.action_low, DYNAMIC5.action_high
    half = 0.5 * (high - low)
    u = pol(X, K)
    moved = np.stack([q(X, K) for q in pols[1:]])  # (corners, N, m)
    shift = moved - u[None]
    inner = (u > low + 0.25 * half) & (u < high - 0.25 * half)
    h = np.broadcast_to(0.25 * half, u.shape)
    # away from U's faces every control moves by exactly ±0.25·half, both ways
    assert inner.any()
    assert np.allclose(np.abs(shift)[:, inner], h[inner])
    assert np.allclose(shift.max(axis=0)[inner], h[inner])
    assert np.allclose(shift.min(axis=0)[inner], -h[inner])
    assert (moved >= low).all() and (moved <= high).all()
    big = perturbed_policies(DYNAMIC5, pol, 0.99)  # far enough to hit U's faces
    assert all(((q(X, K) >= low) & (q(X, K) <= high)).all() for q in big)


def test_successors_of_every_perturbed_policy_side_by_side() -> None:
    pol = _pol()
    plain = observed_successors(DYNAMIC5, pol, X)
    wide = observed_successors(DYNAMIC5, pol, X, control_margin=0.1)
    n_pol = 1 + 2**DYNAMIC5.action_low.size
    assert wide.shape == (X.shape[0], 2 * n_pol, plain.shape[2])
    assert np.array_equal(wide[:, :2], plain)
    last = perturbed_policies(DYNAMIC5, pol, 0.1)[-1]
    assert np.allclose(wide[:, -2:], DYNAMIC5.observe(successors(DYNAMIC5, last, X)))
    # a moved action gives another transition
    assert not np.allclose(wide[:, 2:], np.tile(plain, (1, n_pol - 1, 1)))


@pytest.mark.parametrize("margin", [-0.1, 1.0, 3.0])
def test_a_margin_outside_the_half_range_is_refused(margin: float) -> None:
    with pytest.raises(InputError, match="control_margin"):
        perturbed_policies(DYNAMIC5, _pol(), margin)


def test_the_setting_is_recorded_only_when_used() -> None:
    assert "control_margin" not in BarrierConfig().to_json()
    cfg = apply_overrides(BarrierConfig(), ["control_margin=0.1"])
    assert cfg.control_margin == 0.1
    assert BarrierConfig.from_json(cfg.to_json()).control_margin == 0.1


def test_the_pipeline_refuses_a_bad_margin_before_sampling(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from abfcert.learn import adversarial
    from abfcert.learn.runfolder import RunFolder

    def no_sampling(*_: object) -> None:
        raise AssertionError("sampled before refusing the margin")

    monkeypatch.setattr(adversarial, "prepare_data", no_sampling)
    cfg = replace(BarrierConfig(), control_margin=1.5)
    with pytest.raises(InputError, match="control_margin"):
        adversarial.run_barrier(
            cfg,
            dynamic_linear_controller(),
            RunFolder(tmp_path / "run"),
            instance=DYNAMIC5,
            show_progress=False,
        )
