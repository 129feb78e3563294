"""Property: random candidates whose barrier weights span 1e-90 … 1e308 never crash, never warn,
and every decision the checker takes is true of the real network (mpmath, 113-bit intervals)
at sample points — so no cell whose bounds overflowed is ever certified, proved inside/outside
or proved a violation."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from builders import custom_candidate, layer, to_bytes
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mpmath import libmp
from reference import _raw_mul_iv, raw, raw_point, ref_forward, ref_jacobian

from abfcert.check.grid import Grid
from abfcert.check.run import check_candidate
from abfcert.check.settings import Settings
from abfcert.check.status import CERTIFIED, INSIDE, OUTSIDE, VIOLATION

ACTS = ("tanh", "sigmoid", "softplus")


def _weight(rng: np.random.Generator) -> float:
    """A weight whose magnitude is anywhere from 1e-90 to 1e308 (or an ordinary one)."""
    sign = 1.0 if rng.random() < 0.5 else -1.0
    if rng.random() < 0.5:
        return sign * float(rng.uniform(0.2, 2.0))
    return sign * float(10.0 ** rng.uniform(-90.0, 308.25))


def random_candidate(seed: int) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    m = int(rng.integers(2, 5))
    w1 = [[_weight(rng) for _ in range(2)] for _ in range(m)]
    b1 = [_weight(rng) for _ in range(m)]
    w2 = [[_weight(rng) for _ in range(m)]]
    b2 = [_weight(rng)]
    a, b, c, d, e = (int(x) / 4 for x in rng.integers(-12, 13, 5))  # exact decimals
    return custom_candidate(
        equations={"x": f"{a}*x + {b}*y + 2*kappa", "y": f"{c}*x + {d}*y + {e}*kappa"},
        states=["x", "y"],
        barrier={
            "inputs": [{"source": "x"}, {"source": "y"}],
            "layers": [layer(w1, b1, ACTS[seed % 3]), layer(w2, b2, "identity")],
        },
        domain=([-2.0, -2.0], [2.0, 2.0]),
        cells=[6, 6],
        unsafe=[{"dims": ["x"], "lo": [1.5], "hi": [2.0]}],
        initial=[{"dims": ["x", "y"], "lo": [-0.2, -0.2], "hi": [0.2, 0.2]}],
        disturbances=[{"name": "kappa", "lo": -0.5, "hi": 0.5}],
    )


def _layers(c: dict[str, Any]) -> list[tuple[np.ndarray, np.ndarray, str]]:
    return [
        (np.array(lay["weights"]), np.array(lay["bias"]), lay["activation"])
        for lay in c["barrier"]["layers"]
    ]


def _value_and_lie(
    c: dict[str, Any], x: np.ndarray, kappa: float
) -> tuple[tuple[Any, Any], tuple[Any, Any]]:
    """Enclosures of B(x) and L_f B(x) at the point x for the disturbance value κ."""
    layers = _layers(c)
    pre, out = ref_forward(layers, [raw_point(x[0]), raw_point(x[1])])
    jac = ref_jacobian(layers, pre)[0]
    coef = [
        [float(t.split("*")[0]) for t in c["system"]["equations"][s].split(" + ")]
        for s in ("x", "y")
    ]
    lie_lo = lie_hi = libmp.fzero
    for i in range(2):
        fi = libmp.fzero  # f_i = c0 x + c1 y + c2 κ, exact in mpf
        for cf, v in zip(coef[i], (x[0], x[1], kappa), strict=True):
            fi = libmp.mpf_add(fi, libmp.mpf_mul(raw(cf), raw(v)))
        t_lo, t_hi = _raw_mul_iv(jac[i], (fi, fi))
        lie_lo, lie_hi = libmp.mpf_add(lie_lo, t_lo), libmp.mpf_add(lie_hi, t_hi)
    return out[0], (lie_lo, lie_hi)


def _lt(a: Any, b: float) -> bool:
    return bool(libmp.mpf_lt(a, raw(b)))


def _gt(a: Any, b: float) -> bool:
    return bool(libmp.mpf_gt(a, raw(b)))


@settings(max_examples=30, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.integers(0, 100_000))
def test_huge_weights_never_crash_warn_or_certify_an_overflowed_cell(seed: int) -> None:
    c = random_candidate(seed)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = check_candidate(to_bytes(c), Settings(workers=1, depth=0))
    assert not caught, [str(w.message) for w in caught[:3]]
    cells = res.cells
    grid = Grid.build([-2.0, -2.0], [2.0, 2.0], [6, 6])
    rng = np.random.default_rng(seed)
    row = {int(k): i for i, k in enumerate(cells.b_index)}
    for k in range(grid.n_cells):
        status = int(cells.status[k])
        lo, hi = grid.boxes(np.array([k]))
        for x in rng.uniform(lo[0], hi[0], (2, 2)):
            for kappa in (-0.5, 0.5):
                (b_lo, b_hi), (l_lo, l_hi) = _value_and_lie(c, x, kappa)
                if status == OUTSIDE:  # proved B < 0 on the cell
                    assert not libmp.mpf_ge(b_lo, libmp.fzero), (k, x)
                elif status == INSIDE:  # proved B > 0
                    assert not libmp.mpf_le(b_hi, libmp.fzero), (k, x)
                else:
                    r = row[k]
                    assert not (_lt(b_hi, cells.b_lo[r]) or _gt(b_lo, cells.b_hi[r])), (k, x)
                    # depth 0: the Lie lower bound covers the whole cell, certified or not
                    assert not _lt(l_hi, cells.lie_lo[r]), (k, x, cells.lie_lo[r])
                    if status == CERTIFIED:
                        assert np.isfinite(cells.lie_lo[r]), (k, cells.lie_lo[r])
    w = cells.witnesses
    for j in range(0 if w is None else w.proved.size):
        assert w is not None and int(cells.status[cells.witness_cells[j]]) == VIOLATION
        kappa = float(w.fixed[j, 2])
        (m_lo, _), _ = _value_and_lie(c, w.p_minus[j], kappa)
        (_, p_hi), _ = _value_and_lie(c, w.p_plus[j], kappa)
        assert not libmp.mpf_ge(m_lo, libmp.fzero) and not libmp.mpf_le(p_hi, libmp.fzero)
        for x in rng.uniform(w.box_lo[j], w.box_hi[j], (4, 2)):
            _, (l_lo, _) = _value_and_lie(c, x, kappa)
            assert not _gt(l_lo, w.lie_upper[j]), (j, x)
