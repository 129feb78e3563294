"""The hidden-state box H a candidate over observed dimensions declares, chosen from data.

For a barrier over observations o the checker bounds L_f B for every hidden state h ∈ H and
tries to prove that h stays in H along {B ≥ 0}. H is chosen from the *recorded* full states
(rollouts, never synthesized ones) whose observation lies near the zero level {B = 0}:

* near: the first-order distance to {B = 0} in grid cells, ``|B(o)| / ‖∇B(o) ⊙ w‖₂`` with
  ``w`` the cell widths, is at most ``band``;
* H per hidden dimension: the ``[q, 1 − q]`` quantiles of those states, widened on each side
  by ``margin`` times their spread, then clipped to the instance's full-state box (which keeps
  v_x away from the slip angles' pole at 0).

The share of the near-boundary recorded states outside H is recorded (0 for q = 0). A barrier
whose zero level is far from every recorded state (fewer than ``min_near`` near it: early
rounds, toy runs) falls back to all recorded states, and says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abfcert.learn.instance import Instance
from abfcert.learn.quickcheck import barrier_screen


@dataclass(frozen=True)
class HiddenBoxConfig:
    band: float = 2.0  # grid cells from the zero level
    quantile: float = 0.0  # per side; 0 = min and max
    margin: float = 0.05  # of the spread, per side
    min_near: int = 10


@dataclass(frozen=True)
class HiddenBox:
    lo: np.ndarray
    hi: np.ndarray
    near: np.ndarray  # the recorded full states H was chosen from (near {B = 0})
    outside_share: float | None  # of ``near`` outside [lo, hi]
    fallback: bool = False  # too few near {B = 0}: chosen from all recorded states


def near_zero_level(
    instance: Instance, barrier: dict[str, object], full: np.ndarray, band: float
) -> np.ndarray:
    """Rows of the full states ``full`` whose observation is within ``band`` grid cells of
    {B = 0} (first-order distance)."""
    if full.shape[0] == 0:
        return full
    b, g = barrier_screen(barrier, instance.observe(full))  # type: ignore[arg-type]
    w = (instance.hi - instance.lo) / np.array(instance.grid)
    scale = np.sqrt(((g * w) ** 2).sum(axis=1))
    dist = np.abs(b) / np.maximum(scale, 1e-300)
    return full[dist <= band]  # type: ignore[no-any-return]


def outside(h: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Rows of hidden values outside the box."""
    return ((h < lo) | (h > hi)).any(axis=1)  # type: ignore[no-any-return]


def choose_box(
    instance: Instance, barrier: dict[str, object], recorded: np.ndarray, cfg: HiddenBoxConfig
) -> HiddenBox:
    """H from the recorded full states near {B = 0} (all of them when too few are near)."""
    near = near_zero_level(instance, barrier, recorded, cfg.band)
    fallback = near.shape[0] < cfg.min_near
    src = recorded if fallback else near
    cols = list(instance.hidden_columns)
    h = src[:, cols]
    a = np.quantile(h, cfg.quantile, axis=0)
    b = np.quantile(h, 1.0 - cfg.quantile, axis=0)
    pad = cfg.margin * (b - a)
    lo = np.maximum(a - pad, instance.state_lo[cols])
    hi = np.minimum(b + pad, instance.state_hi[cols])
    return HiddenBox(lo, hi, src, float(outside(h, lo, hi).mean()), fallback)
