"""A reset distribution over grid cells, as a gymnasium wrapper (paper §VI, Fig. 5b).

The barrier's boundary cells — above all those the checker left uncertified — are the states a
policy should practise from. :class:`CellResets` wraps a path-tracking env: on each reset, with
probability ``p_cells`` the episode starts in one of the given cells (else from the env's own
distribution). A cell start first picks the group — the uncertified cells with probability
``p_uncertified``, the certified cells near them otherwise (a group that is empty gives its
share to the other) —, then a cell of the group uniformly, then a state uniformly in the cell;
the states the cells do not cover (the hidden ones of a barrier over observed dimensions) are
drawn uniformly in ``fill_low``/``fill_high``. The wrapped env starts there through its
``options={"state": x}`` reset.

:func:`boundary_cells` takes the cells from a check: every uncertified boundary cell, and every
certified boundary cell within ``radius`` cells (Chebyshev distance in the grid's index) of an
uncertified one; with no uncertified cell, every certified boundary cell.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np


@dataclass(frozen=True)
class Cells:
    """Boxes ``[lo_i, hi_i]`` over the state columns ``columns``; ``uncertified[i]`` marks the
    cells the checker did not certify."""

    lo: np.ndarray  # (n, k)
    hi: np.ndarray  # (n, k)
    uncertified: np.ndarray  # (n,) bool
    columns: tuple[int, ...]

    def __post_init__(self) -> None:
        n, k = self.lo.shape
        if self.hi.shape != (n, k) or self.uncertified.shape != (n,) or len(self.columns) != k:
            raise ValueError("cells: lo, hi (n, k), uncertified (n,) and k columns")
        if not np.all(self.lo <= self.hi):
            raise ValueError("cells: lo must be ≤ hi")

    @property
    def size(self) -> int:
        return int(self.lo.shape[0])

    def contains(self, x: np.ndarray) -> np.ndarray:
        """Per row of full states ``x``, whether its covered columns lie in some cell."""
        z = np.atleast_2d(x)[:, list(self.columns)]
        inside = (self.lo[None] <= z[:, None]) & (z[:, None] <= self.hi[None])
        return inside.all(axis=2).any(axis=1)  # type: ignore[no-any-return]

    def to_json(self) -> dict[str, Any]:
        return {
            "cells": self.size,
            "uncertified": int(self.uncertified.sum()),
            "certified_near": int((~self.uncertified).sum()),
        }


def boundary_cells(result: Any, columns: Sequence[int], radius: int = 2) -> Cells:
    """The reset cells of a check (an :class:`abfcert.check.run.CheckResult`): the uncertified
    boundary cells first, then the certified boundary cells within ``radius`` of them."""
    from abfcert.check.grid import Grid
    from abfcert.check.sections import boundary_status
    from abfcert.check.status import CERTIFIED

    c = result.cells
    cand = result.problem.candidate
    grid = Grid.build(cand.domain.lo, cand.domain.hi, cand.grid.cells)
    status = boundary_status(c)
    unc = c.b_index[status != CERTIFIED]
    cert = c.b_index[status == CERTIFIED]
    if unc.size:
        ui = np.stack(grid.multi_index(unc), axis=1)
        ci = np.stack(grid.multi_index(cert), axis=1) if cert.size else np.empty((0, ui.shape[1]))
        near = np.zeros(cert.size, dtype=bool)
        for a in range(0, ui.shape[0], 256):  # chunked: |cert| × 256 distances at a time
            d = np.abs(ci[:, None, :] - ui[None, a : a + 256, :]).max(axis=2)
            near |= (d <= radius).any(axis=1)
        cert = cert[near]
    flat = np.concatenate([unc, cert]).astype(np.int64)
    lo, hi = grid.boxes(flat)
    flags = np.r_[np.ones(unc.size, dtype=bool), np.zeros(cert.size, dtype=bool)]
    return Cells(np.asarray(lo), np.asarray(hi), flags, tuple(columns))


class CellResets(gym.Wrapper[np.ndarray, np.ndarray, np.ndarray, np.ndarray]):
    """Episodes start in the given cells with probability ``p_cells`` (see the module)."""

    def __init__(
        self,
        env: gym.Env[np.ndarray, np.ndarray],
        cells: Cells | None = None,
        *,
        p_cells: float = 0.3,
        p_uncertified: float = 0.5,
        fill_low: Sequence[float],
        fill_high: Sequence[float],
        seed: int = 0,
    ) -> None:
        super().__init__(env)
        if not (0.0 <= p_cells <= 1.0 and 0.0 <= p_uncertified <= 1.0):
            raise ValueError("p_cells and p_uncertified are probabilities")
        self.p_cells = float(p_cells)
        self.p_uncertified = float(p_uncertified)
        self.fill_low = np.asarray(fill_low, dtype=np.float64)
        self.fill_high = np.asarray(fill_high, dtype=np.float64)
        self.cells = cells
        self.rng = np.random.default_rng(seed)
        self.starts = {"default": 0, "uncertified": 0, "certified_near": 0}

    def set_cells(self, cells: Cells | None) -> None:
        """A new reset distribution (the barrier was refreshed)."""
        self.cells = cells

    def draw(self) -> tuple[np.ndarray, str] | None:
        """A start state and its group, or None for the env's own distribution."""
        c = self.cells
        if c is None or c.size == 0 or self.rng.random() >= self.p_cells:
            return None
        unc = np.nonzero(c.uncertified)[0]
        cert = np.nonzero(~c.uncertified)[0]
        take_unc = cert.size == 0 or (unc.size > 0 and self.rng.random() < self.p_uncertified)
        group, pool = ("uncertified", unc) if take_unc else ("certified_near", cert)
        i = pool[self.rng.integers(pool.size)]
        x = self.rng.uniform(self.fill_low, self.fill_high)
        x[list(c.columns)] = self.rng.uniform(c.lo[i], c.hi[i])
        return x, group

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        opts = dict(options or {})
        drawn = None if "state" in opts else self.draw()
        if drawn is not None:
            opts["state"] = drawn[0]
        group = "default" if drawn is None else drawn[1]
        self.starts[group] += 1
        obs, info = self.env.reset(seed=seed, options=opts or None)
        return obs, {**info, "start": group}


__all__ = ["CellResets", "Cells", "boundary_cells"]
