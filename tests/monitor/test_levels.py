"""Backward propagation: breadth-first levels equal the Bellman recursion they implement."""

from __future__ import annotations

import numpy as np
import pytest

import abfcert.monitor.levels as levels_module
from abfcert.monitor.levels import marking_boxes, propagate


def _bellman(danger, shape, owner, first, k_lo, k_hi, steps):  # type: ignore[no-untyped-def]
    n = int(np.prod(shape))
    level = np.where(danger, 0, steps + 1).astype(int)
    for c in set(owner[first].tolist()):
        if not danger[c]:
            level[c] = 1
    changed = True
    while changed:
        changed = False
        grid = level.reshape(shape)
        for c in range(n):
            if danger[c] or level[c] == 1:
                continue
            best = steps + 1
            for b in np.flatnonzero(owner == c):
                sl = tuple(slice(int(a), int(z) + 1) for a, z in zip(k_lo[b], k_hi[b], strict=True))
                best = min(best, 1 + int(grid[sl].min()))
            best = min(best, steps + 1)
            if best < level[c]:
                level[c] = best
                changed = True
    return level


@pytest.mark.parametrize("enumerated", [256, 1])  # 1: big footprints counted per round
@pytest.mark.parametrize("seed", range(6))
def test_levels_match_the_recursion(
    seed: int, enumerated: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(levels_module, "MAX_ENUMERATED", enumerated)
    rng = np.random.default_rng(seed)
    shape = (6, 5)
    n = 30
    danger = rng.random(n) < 0.15
    owner = np.concatenate([np.flatnonzero(~danger), rng.choice(np.flatnonzero(~danger), 10)])
    first = rng.random(owner.size) < 0.05
    centre = np.stack(np.unravel_index(owner, shape), axis=1)
    k_lo = np.clip(centre + rng.integers(-1, 2, centre.shape), 0, np.array(shape) - 1)
    k_hi = np.clip(k_lo + rng.integers(0, 2, centre.shape), 0, np.array(shape) - 1)
    got = propagate(danger, shape, owner, first, k_lo.astype(np.int32), k_hi.astype(np.int32), 8)
    want = _bellman(danger, shape, owner, first, k_lo, k_hi, 8)
    assert (got == want).all()


def test_a_chain_counts_down() -> None:
    # cells 0…5 in a row, cell 5 dangerous, each cell's successor is the next cell
    danger = np.array([False] * 5 + [True])
    owner = np.arange(5)
    k = np.arange(1, 6).reshape(-1, 1).astype(np.int32)
    first = np.array([False, False, False, False, True])
    lv = propagate(danger, (6,), owner, first, k, k, 10)
    assert lv.tolist() == [5, 4, 3, 2, 1, 0]
    assert propagate(danger, (6,), owner, first, k, k, 3).tolist() == [4, 4, 3, 2, 1, 0]


def test_a_cell_without_boxes_is_refused() -> None:
    with pytest.raises(ValueError, match="at least one box"):
        propagate(
            np.array([False, False]),
            (2,),
            np.array([0]),
            np.array([False]),
            np.zeros((1, 1), np.int32),
            np.zeros((1, 1), np.int32),
            3,
        )


def test_marking_boxes_are_the_ones_that_lower_a_level() -> None:
    danger = np.array([False, False, False, True])
    owner = np.array([0, 0, 1, 2])
    first = np.array([False, False, False, True])
    k_lo = np.array([[0], [1], [2], [3]], dtype=np.int32)
    k_hi = k_lo.copy()
    lv = propagate(danger, (4,), owner, first, k_lo, k_hi, 5)
    assert lv.tolist() == [3, 2, 1, 0]
    mark = marking_boxes(lv, (4,), owner, first, k_lo, k_hi, 5)
    # box 0 meets only cell 0 (level 3) and box 1 meets cell 1 (level 2): both ≤ N − 1
    assert mark.tolist() == [True, True, True, True]
    lv = propagate(danger, (4,), owner, first, k_lo, k_hi, 2)
    assert lv.tolist() == [3, 2, 1, 0]  # cell 0: beyond N = 2
    mark = marking_boxes(lv, (4,), owner, first, k_lo, k_hi, 2)
    assert mark.tolist() == [False, False, True, True]
