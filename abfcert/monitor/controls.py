"""The held control's bounds: once per base cell, then cheaply for its sub-cells.

Over a base cell X (× H × W × S) the saturated controller is bounded as the checker bounds it
(:func:`abfcert.check.bounds.control_bounds`: CROWN for ReLU networks, interval arithmetic
for analytic laws, saturation exactly as the environment clips). A sub-cell's controls lie in
its cell's bound, but a cell's bound covers the whole cell — across a 0.36 m/s speed cell a
policy's acceleration can swing by metres per second squared. So a sub-cell Y gets, intersected
with its cell's bound:

* ReLU networks with CROWN: CROWN's *linear* bounds of the network's last pre-activation,
  which hold over all of X, minimised and maximised over Y
  (:func:`abfcert.interval.crown.linear_bounds_over`), then the output activation, a float32
  controller's evaluation error (its bound over X, which holds on Y), the squash and the
  saturation — no second CROWN pass;
* analytic laws: the law bounded over Y itself (cheap);
* anything else: the cell's bound.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abfcert.check.bounds import control_bounds, variable_boxes
from abfcert.check.problem import AnalyticPolicy, MLPPolicy, Problem
from abfcert.interval import elementary as iv
from abfcert.interval.batching import map_fixed_batches
from abfcert.interval.core import Interval
from abfcert.interval.crown import LinearBounds, linear_bounds_over, output_linear_bounds
from abfcert.interval.float32 import output_error, squash_error
from abfcert.interval.rounding import F64, down, up


@dataclass(frozen=True)
class CellControls:
    """Per base cell: the saturated control bounds and, for CROWN policies, the linear forms."""

    u_lo: F64
    u_hi: F64
    forms: LinearBounds | None
    e_y: F64 | None = None  # a float32 controller's output error over the cell

    def take(self, rows: np.ndarray) -> CellControls:
        f = self.forms
        forms = (
            None
            if f is None
            else LinearBounds(
                f.lower[rows],
                f.lower_const[rows],
                f.upper[rows],
                f.upper_const[rows],
                f.z_lo[rows],
                f.z_hi[rows],
            )
        )
        e_y = None if self.e_y is None else self.e_y[rows]
        return CellControls(self.u_lo[rows], self.u_hi[rows], forms, e_y)


def _crown_policy(p: Problem) -> MLPPolicy | None:
    pol = p.policy
    return pol if isinstance(pol, MLPPolicy) and pol.crown is not None else None


def _saturate(p: Problem, lo: F64, hi: F64) -> tuple[F64, F64]:
    lo = np.where(np.isnan(lo), p.control_lo, np.clip(lo, p.control_lo, p.control_hi))
    hi = np.where(np.isnan(hi), p.control_hi, np.clip(hi, p.control_lo, p.control_hi))
    return lo, hi


def _float32_error(pol: MLPPolicy, n_lo: F64, n_hi: F64) -> F64 | None:
    """A float32 controller's a priori output error over the normalised input boxes."""
    return None if pol.float32 is None else output_error(pol.float32, n_lo, n_hi)


def _finish(pol: MLPPolicy, z: Interval, e_y: F64 | None) -> tuple[F64, F64]:
    """The network's last pre-activation bounds ``z`` → control bounds, exactly as
    :meth:`MLPPolicy.bounds` finishes CROWN's output bounds: the output activation; for a
    float32 controller its a priori output error ``e_y`` (over a box containing the inputs)
    and the squash's own; the squash and rescale. A test holds the two equal on whole cells,
    so a change there cannot go unnoticed here."""
    y = pol.net.layers[-1].activation.value(z)
    if e_y is not None:
        y = Interval(down(y.lo - e_y), up(y.hi + e_y))
    if pol.squash == "tanh":
        assert pol.low is not None and pol.high is not None
        t = iv.tanh(y)
        half = Interval.of(0.5 * (pol.high - pol.low))  # exact: low, high floats
        half = Interval(np.nextafter(half.lo, -np.inf), np.nextafter(half.hi, np.inf))
        y = Interval.of(pol.low) + (t + 1.0) * half
        if e_y is not None:  # the squash's own float32 operations
            e_u = squash_error(np.zeros_like(e_y), pol.low, pol.high)
            y = Interval(down(y.lo - e_u), up(y.hi + e_u))
    lo, hi = np.empty_like(y.lo), np.empty_like(y.hi)
    lo[:, list(pol.order)], hi[:, list(pol.order)] = y.lo, y.hi
    return lo, hi


def cell_controls(p: Problem, lo: F64, hi: F64) -> CellControls:
    """Bounds (and linear forms) over each base cell, on fixed row batches."""
    n_u = p.control_lo.size
    if lo.shape[0] == 0:
        return CellControls(np.empty((0, n_u)), np.empty((0, n_u)), None)

    pol = _crown_policy(p)
    if pol is None:

        def rows(a: F64, b: F64) -> tuple[F64, F64]:
            return control_bounds(p, *variable_boxes(p, a, b))

        u_lo, u_hi = map_fixed_batches(rows, [lo, hi])
        return CellControls(u_lo, u_hi, None)
    crown = pol.crown
    assert crown is not None

    n_out = pol.net.layers[-1].weight.shape[0]

    def forms(a: F64, b: F64) -> tuple[F64, ...]:
        n_lo, n_hi = pol.normaliser.boxes(*variable_boxes(p, a, b))
        f = output_linear_bounds(crown, n_lo, n_hi)
        e_y = _float32_error(pol, n_lo, n_hi)
        # z_lo, z_hi are CROWN's bounds over the cell (∩ IBP): the controls exactly as
        # control_bounds derives them
        u_lo, u_hi = _saturate(p, *_finish(pol, Interval(f.z_lo, f.z_hi), e_y))
        e = np.full((a.shape[0], n_out), np.nan) if e_y is None else e_y
        return u_lo, u_hi, e, f.lower, f.lower_const, f.upper, f.upper_const, f.z_lo, f.z_hi

    u_lo, u_hi, e, *rest = map_fixed_batches(forms, [lo, hi])
    return CellControls(u_lo, u_hi, LinearBounds(*rest), None if pol.float32 is None else e)


def sub_controls(p: Problem, cell: CellControls, lo: F64, hi: F64) -> tuple[F64, F64]:
    """Control bounds over sub-cells ``[lo, hi]``, row k inside the base cell of ``cell``'s
    row k (see the module doc)."""
    if lo.shape[0] == 0:
        return cell.u_lo, cell.u_hi
    v_lo, v_hi = variable_boxes(p, lo, hi)
    pol = _crown_policy(p)
    if cell.forms is not None and pol is not None:
        n_lo, n_hi = pol.normaliser.boxes(v_lo, v_hi)
        z_lo, z_hi = linear_bounds_over(cell.forms, np.arange(lo.shape[0]), n_lo, n_hi)
        # the cell's float32 error bound holds at every input of the cell, so of the sub-cell
        o_lo, o_hi = _saturate(p, *_finish(pol, Interval(z_lo, z_hi), cell.e_y))
    elif isinstance(p.policy, AnalyticPolicy):
        o_lo, o_hi = control_bounds(p, v_lo, v_hi)
    else:
        return cell.u_lo, cell.u_hi
    return np.maximum(cell.u_lo, o_lo), np.minimum(cell.u_hi, o_hi)


def concat_controls(parts: list[CellControls]) -> CellControls:
    """The rows of several :class:`CellControls`, in order."""
    if not parts:
        raise ValueError("nothing to concatenate")
    u_lo = np.concatenate([c.u_lo for c in parts])
    u_hi = np.concatenate([c.u_hi for c in parts])
    if any(c.forms is None for c in parts):
        return CellControls(u_lo, u_hi, None)
    fields = ("lower", "lower_const", "upper", "upper_const", "z_lo", "z_hi")
    forms = LinearBounds(*(np.concatenate([getattr(c.forms, f) for c in parts]) for f in fields))
    return CellControls(u_lo, u_hi, forms)
