"""Sub-cell control bounds: inside their cell's bound, containing the policy's actual (clipped)
outputs, and tighter than the cell's on small sub-cells — for the shipped SAC policy (CROWN
linear forms) and for an analytic law."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from abfcert.check.bounds import control_bounds, variable_boxes
from abfcert.check.grid import Grid
from abfcert.check.problem import Problem, compile_candidate
from abfcert.monitor.controls import cell_controls, sub_controls
from abfcert.monitor.mesh import Mesh
from abfcert.monitor.simulate import held_control
from abfcert.schema import load_candidate
from tests.builders import to_bytes
from tests.check.cases import kinematic_stanley

ROOT = Path(__file__).resolve().parents[2]


def _problem(name: str) -> Problem:
    if name.startswith("sac"):
        c = json.loads((ROOT / "certificates" / "kinematic" / "candidate.json").read_bytes())
        if name == "sac-float32":
            c["controller"]["precision"] = "float32"
        return compile_candidate(load_candidate(json.dumps(c).encode()))
    return compile_candidate(load_candidate(to_bytes(kinematic_stanley())))


@pytest.mark.parametrize("name", ["sac", "sac-float32"])
def test_cell_controls_are_the_checkers(name: str) -> None:
    """On whole cells the linear-form path gives exactly the checker's control bounds (so a
    change in how the checker finishes them, e.g. a new error term, fails here)."""
    p = _problem(name)
    c = p.candidate
    grid = Grid.build(c.domain.lo, c.domain.hi, c.grid.cells)
    cells = np.sort(np.random.default_rng(2).choice(grid.n_cells, 600, replace=False))
    lo, hi = grid.boxes(cells)
    cc = cell_controls(p, lo, hi)
    want = control_bounds(p, *variable_boxes(p, lo, hi))
    assert np.array_equal(cc.u_lo, want[0]) and np.array_equal(cc.u_hi, want[1])
    # and the sub-cell path over the whole cell reproduces them, up to the rounding of
    # re-evaluating the linear forms (float32 error terms are ~1e-6: far above that)
    again = sub_controls(p, cc, lo, hi)
    tol = 1e-12 * (1.0 + np.abs(want[0]))
    assert (np.abs(again[0] - want[0]) <= tol).all() and (np.abs(again[1] - want[1]) <= tol).all()


def test_a_float32_controller_widens_the_bounds() -> None:
    c64, c32 = _problem("sac"), _problem("sac-float32")
    grid = Grid.build(c64.candidate.domain.lo, c64.candidate.domain.hi, c64.candidate.grid.cells)
    lo, hi = grid.boxes(np.arange(0, grid.n_cells, 997))
    a, b = cell_controls(c64, lo, hi), cell_controls(c32, lo, hi)
    assert (b.u_lo <= a.u_lo).all() and (b.u_hi >= a.u_hi).all()
    assert ((b.u_hi - b.u_lo) > (a.u_hi - a.u_lo)).any()


@pytest.mark.parametrize("name", ["sac", "sac-float32", "stanley"])
def test_sub_cell_controls_contain_the_policy(name: str) -> None:
    p = _problem(name)
    c = p.candidate
    grid = Grid.build(c.domain.lo, c.domain.hi, c.grid.cells)
    mesh = Mesh.build(grid, (2, 2, 8))
    rng = np.random.default_rng(5)
    cells = np.sort(rng.choice(grid.n_cells, 300, replace=False))
    lo, hi = grid.boxes(cells)
    cc = cell_controls(p, lo, hi)
    fine, parent = mesh.children(cells)
    f_lo, f_hi = mesh.fine.boxes(fine)
    u_lo, u_hi = sub_controls(p, cc.take(parent), f_lo, f_hi)
    assert (u_lo >= cc.u_lo[parent]).all() and (u_hi <= cc.u_hi[parent]).all()
    assert (u_lo <= u_hi).all()
    kappa = p.var_lo[list(p.disturbance_columns)]
    for _ in range(5):
        x = f_lo + rng.random(f_lo.shape) * (f_hi - f_lo)
        w = kappa + rng.random((x.shape[0], kappa.size)) * (-2 * kappa)
        u = held_control(p, x, w)
        assert ((u >= u_lo) & (u <= u_hi)).all()
    ratio = (u_hi - u_lo) / np.maximum(cc.u_hi[parent] - cc.u_lo[parent], 1e-300)
    wide = (cc.u_hi[parent] - cc.u_lo[parent]) > 1e-3
    assert np.median(ratio[wide]) < 0.9
