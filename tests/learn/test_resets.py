"""The cell reset distribution (issue 16): draws only from the given cells, in the stated
proportions of groups, and the wrapped env still passes gymnasium's checker."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("gymnasium")

from abfcert.learn.env import KinematicPathTrackingEnv
from abfcert.learn.resets import CellResets, Cells

pytestmark = pytest.mark.learn

LO, HI = np.array([-2.4, -0.9, 24.5]), np.array([2.4, 0.9, 35.5])
FILL = ((-1.5, -0.3, 25.0), (1.5, 0.3, 35.0))


@st.composite
def cells(draw: st.DrawFn) -> Cells:
    """1–6 random boxes in the kinematic domain, each marked uncertified or not."""
    n = draw(st.integers(1, 6))
    u = np.array(draw(st.lists(st.floats(0, 1), min_size=6 * n, max_size=6 * n))).reshape(n, 2, 3)
    a, b = LO + (HI - LO) * u[:, 0], LO + (HI - LO) * u[:, 1]
    flags = np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n)))
    return Cells(np.minimum(a, b), np.maximum(a, b), flags, (0, 1, 2))


def _wrapped(c: Cells | None, p_cells: float, p_unc: float = 0.5, seed: int = 0) -> CellResets:
    env = KinematicPathTrackingEnv()
    return CellResets(
        env, c, p_cells=p_cells, p_uncertified=p_unc, fill_low=FILL[0], fill_high=FILL[1], seed=seed
    )


@settings(max_examples=40, deadline=None)
@given(cells(), st.floats(0, 1), st.integers(0, 2**16))
def test_cell_starts_lie_in_the_given_cells(c: Cells, p_unc: float, seed: int) -> None:
    w = _wrapped(c, 1.0, p_unc, seed)
    for i in range(20):
        _, info = w.reset(seed=seed + i if i == 0 else None)
        x = w.unwrapped.state
        assert info["start"] in ("uncertified", "certified_near")
        group = c.uncertified if info["start"] == "uncertified" else ~c.uncertified
        sub = Cells(c.lo[group], c.hi[group], c.uncertified[group], c.columns)
        assert sub.contains(x)[0]


@settings(max_examples=20, deadline=None)
@given(cells(), st.integers(0, 2**16))
def test_no_cell_start_without_mixing(c: Cells, seed: int) -> None:
    w = _wrapped(c, 0.0, seed=seed)
    for _ in range(10):
        _, info = w.reset()
        x = w.unwrapped.state
        assert info["start"] == "default"
        assert np.all((np.array(FILL[0]) <= x) & (x <= np.array(FILL[1])))


def test_mixing_probability_and_group_shares() -> None:
    """p_cells = 0.3, p_uncertified = 0.5 over 4,000 resets: the shares are within 4 σ."""
    c = Cells(
        np.array([[0.0, 0.0, 30.0], [1.0, 0.1, 31.0]]),
        np.array([[0.1, 0.01, 30.1], [1.1, 0.11, 31.1]]),
        np.array([True, False]),
        (0, 1, 2),
    )
    w = _wrapped(c, 0.3, 0.5, seed=3)
    n = 4000
    for _ in range(n):
        w.reset()
    s = w.starts
    cell = s["uncertified"] + s["certified_near"]
    assert abs(cell / n - 0.3) < 4 * np.sqrt(0.3 * 0.7 / n)
    assert abs(s["uncertified"] / cell - 0.5) < 4 * np.sqrt(0.25 / cell)


def test_an_empty_group_gives_its_share_to_the_other() -> None:
    c = Cells(
        np.array([[0.0, 0.0, 30.0]]), np.array([[0.1, 0.01, 30.1]]), np.array([False]), (0, 1, 2)
    )
    w = _wrapped(c, 1.0, 1.0)
    assert all(w.reset()[1]["start"] == "certified_near" for _ in range(20))


def test_an_explicit_start_state_wins() -> None:
    c = Cells(
        np.array([[0.0, 0.0, 30.0]]), np.array([[0.1, 0.01, 30.1]]), np.array([True]), (0, 1, 2)
    )
    w = _wrapped(c, 1.0)
    _, info = w.reset(options={"state": [1.0, 0.2, 29.0]})
    assert info["start"] == "default" and np.allclose(w.unwrapped.state, [1.0, 0.2, 29.0])


def test_cells_reject_bad_shapes() -> None:
    with pytest.raises(ValueError):
        Cells(np.zeros((2, 3)), np.zeros((2, 2)), np.zeros(2, bool), (0, 1, 2))
    with pytest.raises(ValueError):
        Cells(np.ones((1, 3)), np.zeros((1, 3)), np.zeros(1, bool), (0, 1, 2))


@pytest.mark.filterwarnings("ignore:.*symmetric and normalized space")
@pytest.mark.filterwarnings("ignore:.*different from the unwrapped version")
def test_wrapped_env_passes_gymnasium_checker() -> None:
    from gymnasium.utils.env_checker import check_env

    c = Cells(
        np.array([[0.0, 0.0, 30.0]]), np.array([[0.5, 0.1, 31.0]]), np.array([True]), (0, 1, 2)
    )
    check_env(_wrapped(c, 0.5), skip_render_check=True)
