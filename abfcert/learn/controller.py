"""The candidate's MLP controller block evaluated in float64 numpy (rollouts, tests).

Exactly the semantics the checker bounds: network input ``(source − offset)/scale`` with each
source a column of the variable table (the states, then the curvature κ), layers
``σ(W z + b)`` (W out × in), then with ``squash = tanh`` ``u_j = low_j + (tanh(y_j) +
1)(high_j − low_j)/2`` (with ``none``, ``u_j = y_j``) and the clip to the actuator box.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from abfcert.learn.instance import KAPPA, STATES

_ACT = {
    "relu": lambda z: np.maximum(z, 0.0),
    "identity": lambda z: z,
    "tanh": np.tanh,
}


@dataclass(frozen=True)
class Controller:
    columns: tuple[int, ...]  # variable-table column read by each network input
    offset: np.ndarray
    scale: np.ndarray
    layers: tuple[tuple[np.ndarray, np.ndarray, str], ...]
    low: np.ndarray
    high: np.ndarray
    order: tuple[int, ...]  # network output j drives control order[j]
    u_low: np.ndarray
    u_high: np.ndarray
    squash: str = "tanh"

    @staticmethod
    def from_block(
        block: dict[str, Any],
        u_low: np.ndarray,
        u_high: np.ndarray,
        controls: tuple[str, ...],
        variables: tuple[str, ...] = (*STATES, KAPPA),
    ) -> Controller:
        """``variables``: the variable table's columns (the states, then κ)."""
        inputs = block["inputs"]
        layers = tuple(
            (
                np.array(l["weights"], dtype=np.float64),
                np.array(l["bias"], dtype=np.float64),
                l["activation"],
            )
            for l in block["layers"]
        )
        out = block.get("output", {})
        squash = out.get("squash", "none")
        nan = np.full(len(block["controls"]), np.nan)
        return Controller(
            tuple(variables.index(m["source"]) for m in inputs),
            np.array([m.get("offset", 0.0) for m in inputs], dtype=np.float64),
            np.array([m.get("scale", 1.0) for m in inputs], dtype=np.float64),
            layers,
            np.array(out["low"], dtype=np.float64) if squash == "tanh" else nan,
            np.array(out["high"], dtype=np.float64) if squash == "tanh" else nan,
            tuple(controls.index(c) for c in block["controls"]),
            np.asarray(u_low, dtype=np.float64),
            np.asarray(u_high, dtype=np.float64),
            squash,
        )

    def raw(self, x: np.ndarray, kappa: np.ndarray | None = None) -> np.ndarray:
        """Squashed network outputs in network order, before saturation."""
        var = np.atleast_2d(x)
        if max(self.columns) >= var.shape[1]:  # the network reads κ: append its column
            if kappa is None:
                raise ValueError("this controller reads the curvature: pass kappa")
            k = np.broadcast_to(
                np.asarray(kappa, dtype=np.float64).reshape(-1, 1), (var.shape[0], 1)
            )
            var = np.concatenate([var, k], axis=1)
        z = (var[:, list(self.columns)] - self.offset) / self.scale
        for w, b, act in self.layers:
            z = _ACT[act](z @ w.T + b)
        if self.squash == "none":
            return z  # type: ignore[no-any-return]
        return self.low + (np.tanh(z) + 1.0) * (0.5 * (self.high - self.low))  # type: ignore[no-any-return]

    def __call__(self, x: np.ndarray, kappa: np.ndarray | None = None) -> np.ndarray:
        """Controls in the model's order, saturated to the actuator box; rows of ``x`` are
        full states, ``kappa`` the current curvature per row (needed only by networks that
        read it)."""
        y = self.raw(x, kappa)
        u = np.empty_like(y)
        u[:, list(self.order)] = y
        return np.clip(u, self.u_low, self.u_high)  # type: ignore[no-any-return]


@dataclass(frozen=True)
class AnalyticLaw:
    """The candidate's analytic controller block (e.g. Stanley) evaluated in float64 through
    the checker's own parser and expression compiler (the very expressions it bounds),
    saturated to the actuator box."""

    program: Any  # abfcert.interval.compiler.Program over the variable table
    order: tuple[int, ...]  # law j drives control order[j]
    n_vars: int
    u_low: np.ndarray
    u_high: np.ndarray

    @staticmethod
    def from_block(
        block: dict[str, Any],
        u_low: np.ndarray,
        u_high: np.ndarray,
        controls: tuple[str, ...],
        variables: tuple[str, ...] = (*STATES, KAPPA),
    ) -> AnalyticLaw:
        from fractions import Fraction

        import sympy

        from abfcert.interval.compiler import Program
        from abfcert.systems.language import symbol
        from abfcert.systems.parser import parse_expression

        params = dict(block.get("parameters", {}))
        exact = {symbol(k): sympy.Rational(Fraction(v)) for k, v in params.items()}
        names = [*variables, *params]
        laws = [
            parse_expression(block["laws"][u], names, field=f"controller.laws.{u}").subs(exact)
            for u in controls
        ]
        return AnalyticLaw(
            Program(laws, [symbol(v) for v in variables]),
            tuple(range(len(controls))),
            len(variables),
            np.asarray(u_low, dtype=np.float64),
            np.asarray(u_high, dtype=np.float64),
        )

    def __call__(self, x: np.ndarray, kappa: np.ndarray | None = None) -> np.ndarray:
        """Controls in the model's order, saturated; rows of ``x`` are full states."""
        var = np.atleast_2d(x)
        if var.shape[1] < self.n_vars:
            k = np.zeros(var.shape[0]) if kappa is None else np.asarray(kappa, dtype=np.float64)
            k = np.broadcast_to(k.reshape(-1), (var.shape[0],))
            var = np.column_stack([var, k])
        outs = self.program.evaluate_point([var[:, i] for i in range(var.shape[1])])
        u = np.stack([np.broadcast_to(o, var.shape[:1]) for o in outs], axis=1)
        return np.clip(u, self.u_low, self.u_high)  # type: ignore[no-any-return]
