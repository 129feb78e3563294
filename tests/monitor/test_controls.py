"""Sub-cell control bounds: inside their cell's bound, containing the policy's actual (clipped)
outputs, and tighter than the cell's on small sub-cells — for the shipped SAC policy (CROWN
linear forms) and for an analytic law."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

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
    if name == "sac":
        data = (ROOT / "certificates" / "kinematic" / "candidate.json").read_bytes()
    else:
        data = to_bytes(kinematic_stanley())
    return compile_candidate(load_candidate(data))


@pytest.mark.parametrize("name", ["sac", "stanley"])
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
