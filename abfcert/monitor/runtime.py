"""The runtime monitor: ``Monitor.load(path)`` verifies a monitor file; ``check(x)`` reads it.

A reading is a grid lookup, O(1) per state: the cell k_i along each dimension is
``#{inner edges < x_i}`` (the checker's own float edges, exact comparisons; a point on a shared
face goes to the lower cell, which contains it), and the cell's level ℓ gives

* ℓ = N + 1: safe for N steps (the horizon);
* 1 ≤ ℓ ≤ N: safe for ℓ − 1 steps — danger (a leak, an outside cell, the domain's edge) may be
  reached in period ℓ;
* ℓ = 0: the state is in a dangerous cell now (outside {B ≥ 0} or a leak).

A state outside the grid, or with a NaN or infinite coordinate, reads 0 steps: it is an alert,
never "safe". ``alert`` is ``steps < horizon`` (the monitor's N unless a shorter horizon is
asked for). What "safe for s steps" means exactly is the monitor file's claim.
"""

from __future__ import annotations

import math
from bisect import bisect_left
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey

from abfcert.check.grid import Grid
from abfcert.errors import InputError
from abfcert.monitor.file import open_monitor
from abfcert.monitor.mesh import Mesh, edges_digest
from abfcert.schema import monitor as mm
from abfcert.schema import read_bytes

SAFE, MAY_REACH, DANGEROUS, OUTSIDE_GRID, NOT_FINITE = 0, 1, 2, 3, 4
REASONS = (
    "safe for the horizon",
    "danger may be reached within the horizon",
    "in a dangerous cell (outside {B ≥ 0} or a leak)",
    "outside the monitor's grid",
    "not a finite state",
)
MAX_MONITOR_BYTES = 256 * 1024 * 1024


@dataclass(frozen=True, slots=True)
class Reading:
    """One state's reading: guaranteed safe ``steps``, ``alert`` (steps < horizon), why."""

    steps: int
    alert: bool
    code: int
    level: int

    @property
    def reason(self) -> str:
        return REASONS[self.code]


@dataclass(frozen=True)
class Readings:
    """Readings of many states (arrays aligned with the rows); ``code`` as in :data:`REASONS`."""

    steps: np.ndarray
    alert: np.ndarray
    code: np.ndarray
    level: np.ndarray


def _reading(level: int, steps: int, horizon: int) -> Reading:
    if level == 0:
        return Reading(0, True, DANGEROUS, 0)
    s = min(level - 1, steps)
    return Reading(s, s < horizon, SAFE if s >= horizon else MAY_REACH, level)


class Monitor:
    """A verified monitor (build one with :meth:`load` or :meth:`from_bytes`)."""

    def __init__(
        self,
        predicate: mm.MonitorPredicate,
        levels: np.ndarray,
        *,
        keyid: str = "",
        key_trusted: bool = False,
        example_key: bool = False,
        horizon: int | None = None,
    ) -> None:
        g = predicate.grid
        self.predicate = predicate
        self.dims: tuple[str, ...] = tuple(g.dims)
        self.steps: int = predicate.horizon.steps
        self.dt: float = predicate.horizon.dt
        self.horizon: int = self.steps if horizon is None else int(horizon)
        if not 1 <= self.horizon <= self.steps:
            raise InputError(f"the horizon must be in 1 … {self.steps} steps")
        self.keyid, self.key_trusted, self.example_key = keyid, key_trusted, example_key
        mesh = Mesh.build(Grid.build(list(g.lo), list(g.hi), list(g.cells)), g.refine)
        if edges_digest(mesh.fine) != g.edges_sha256:
            raise InputError(
                "this machine computes other grid edges than the monitor's builder "
                "(edges_sha256 differs): its levels cannot be looked up here",
                field="monitor.grid",
            )
        self.mesh = mesh
        self.grid = mesh.fine
        self.shape = self.grid.shape
        self.levels = np.ascontiguousarray(levels, dtype=np.uint8).reshape(self.shape)
        self._flat = self.levels.ravel()
        self._bytes = self._flat.tobytes()
        self._inner = [e[1:-1] for e in self.grid.edges]
        self._inner_lists = [e.tolist() for e in self._inner]
        self._lo = [float(e[0]) for e in self.grid.edges]
        self._hi = [float(e[-1]) for e in self.grid.edges]
        self._strides = [int(np.prod(self.shape[a + 1 :])) for a in range(len(self.shape))]
        self._by_level = [_reading(k, self.steps, self.horizon) for k in range(self.steps + 2)]
        self._outside = Reading(0, True, OUTSIDE_GRID, 0)
        self._not_finite = Reading(0, True, NOT_FINITE, 0)
        lv = np.arange(self.steps + 2)
        self._steps_of = np.where(lv == 0, 0, np.minimum(lv - 1, self.steps)).astype(np.int16)
        self._code_of = np.where(
            lv == 0, DANGEROUS, np.where(self._steps_of >= self.horizon, SAFE, MAY_REACH)
        ).astype(np.uint8)

    # ---------------------------------------------------------------- loading
    @staticmethod
    def from_bytes(
        data: bytes,
        trusted_keys: Sequence[Ed25519PublicKey] | None = None,
        *,
        horizon: int | None = None,
    ) -> Monitor:
        """Verify a monitor file's bytes (:func:`abfcert.monitor.file.open_monitor`)."""
        m = open_monitor(data, trusted_keys)
        v = m.verified
        return Monitor(
            m.predicate,
            m.levels,
            keyid=v.keyid,
            key_trusted=v.key_trusted,
            example_key=v.is_example_key,
            horizon=horizon,
        )

    @staticmethod
    def load(
        path: str | Path,
        trusted_keys: Sequence[Ed25519PublicKey] | None = None,
        *,
        horizon: int | None = None,
    ) -> Monitor:
        """Read and verify a monitor file. Without ``trusted_keys`` only the shipped example key
        is accepted (integrity, not authority)."""
        data = read_bytes(path, what="monitor", limit=MAX_MONITOR_BYTES)
        return Monitor.from_bytes(data, trusted_keys, horizon=horizon)

    # ---------------------------------------------------------------- readings
    def check(self, x: Sequence[float] | Mapping[str, float] | np.ndarray) -> Reading:
        """The reading of one state (coordinates in :attr:`dims` order, or a mapping by name)."""
        if isinstance(x, Mapping):
            try:
                x = [x[d] for d in self.dims]
            except KeyError as exc:
                raise InputError(f"the state has no coordinate {exc.args[0]!r}") from None
        if len(x) != len(self.dims):
            raise InputError(
                f"a state has {len(self.dims)} coordinates ({', '.join(self.dims)}), got {len(x)}"
            )
        flat = 0
        for a, xa in enumerate(x):
            try:
                v = float(xa)
            except (TypeError, ValueError):
                raise InputError(f"coordinate {self.dims[a]} is not a number") from None
            if not math.isfinite(v):
                return self._not_finite
            if v < self._lo[a] or v > self._hi[a]:
                return self._outside
            flat += bisect_left(self._inner_lists[a], v) * self._strides[a]
        return self._by_level[self._bytes[flat]]

    def check_many(self, xs: np.ndarray | Sequence[Sequence[float]]) -> Readings:
        """Readings of the rows of ``xs`` (shape (m, d), columns in :attr:`dims` order)."""
        arr = np.asarray(xs, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != len(self.dims):
            raise InputError(
                f"states must be an array of shape (m, {len(self.dims)}) over "
                f"({', '.join(self.dims)}), got shape {arr.shape}"
            )
        m = arr.shape[0]
        finite = np.isfinite(arr).all(axis=1)
        inside = finite.copy()
        flat = np.zeros(m, dtype=np.int64)
        for a in range(arr.shape[1]):
            col = arr[:, a]
            inside &= (col >= self._lo[a]) & (col <= self._hi[a])
            flat += np.searchsorted(self._inner[a], col, side="left") * self._strides[a]
        flat = np.where(inside, flat, 0)
        level = np.where(inside, self._flat[flat], 0).astype(np.uint8)
        steps = np.where(inside, self._steps_of[level], 0).astype(np.int16)
        code = np.where(
            inside, self._code_of[level], np.where(finite, OUTSIDE_GRID, NOT_FINITE)
        ).astype(np.uint8)
        return Readings(steps, code != SAFE, code, level)


__all__ = [
    "DANGEROUS",
    "MAY_REACH",
    "NOT_FINITE",
    "OUTSIDE_GRID",
    "REASONS",
    "SAFE",
    "Monitor",
    "Reading",
    "Readings",
]
