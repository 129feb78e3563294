"""The one-period enclosure contains every simulated solution (held control anywhere in its
bound, disturbances switching at random inside W), and it is not vacuous."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from abfcert.check.bounds import variable_boxes
from abfcert.check.problem import Problem, compile_candidate
from abfcert.monitor.enclosure import one_step, sub_period_bounds
from abfcert.monitor.reach import held_controls
from abfcert.schema import load_candidate
from tests.builders import to_bytes
from tests.check.cases import kinematic_stanley
from tests.monitor import systems

CASES: dict[str, Any] = {
    "kinematic": (kinematic_stanley, 0.01),
    "leaky": (systems.leaky, 0.05),
    "drift": (systems.drift, 0.05),
}


def _problem(name: str) -> Problem:
    make, _ = CASES[name]
    return compile_candidate(load_candidate(to_bytes(make())))


def _boxes(p: Problem, n: int, rng: np.random.Generator, scale: float) -> tuple[Any, Any]:
    span = p.domain_hi - p.domain_lo
    centre = p.domain_lo + span * rng.uniform(0.25, 0.75, (n, span.size))
    half = 0.5 * scale * span * rng.uniform(0.1, 1.0, (n, span.size))
    return centre - half, centre + half


def _rhs(p: Problem, x: np.ndarray, u: np.ndarray, w: np.ndarray) -> np.ndarray:
    cols = [*x.T, *u.T, *w.T]
    return np.stack(p.f.evaluate_point(cols), axis=1)


def _containment(name: str, scale: float, shrink: float = 1.0) -> tuple[bool, bool, Any]:
    """Simulate from random points of random boxes; whether every path point stayed in the
    tube and every endpoint in the endpoint box (both shrunk about their centres by
    ``shrink`` for the mutation test)."""
    p = _problem(name)
    dt = CASES[name][1]
    rng = np.random.default_rng(11)
    n, per_box, sub = 200, 20, 50
    lo, hi = _boxes(p, n, rng, scale)
    u_lo, u_hi = held_controls(p, lo, hi)
    v_lo, v_hi = variable_boxes(p, lo, hi)
    st = one_step(p, v_lo, v_hi, lo, hi, u_lo, u_hi, dt, 4)

    def shrunk(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        mid, rad = 0.5 * (a + b), 0.5 * (b - a) * shrink
        return mid - rad, mid + rad

    t_lo, t_hi = shrunk(st.tube_lo, st.tube_hi)
    e_lo, e_hi = shrunk(st.end_lo, st.end_hi)
    rows = np.repeat(np.flatnonzero(st.ok), per_box)
    x = lo[rows] + rng.uniform(size=(rows.size, lo.shape[1])) * (hi - lo)[rows]
    # the held control: a corner of its bound for half the samples, uniform inside otherwise
    a, b = u_lo[rows], u_hi[rows]
    corner = np.where(rng.integers(0, 2, a.shape) == 1, b, a)
    inner = a + rng.random(a.shape) * (b - a)
    u = np.where(rng.random((rows.size, 1)) < 0.5, corner, inner)
    cols = list(p.disturbance_columns)
    w_lo, w_hi = p.var_lo[cols], p.var_hi[cols]
    h = dt / sub
    order = [p.states.index(d) for d in p.dims]
    s = np.empty_like(x)
    s[:, order] = x
    in_tube = True
    for _ in range(sub):  # RK4 with the disturbance switching at random between corners
        w = w_lo + rng.integers(0, 2, (rows.size, len(cols))) * (w_hi - w_lo)
        k1 = _rhs(p, s, u, w)
        k2 = _rhs(p, s + 0.5 * h * k1, u, w)
        k3 = _rhs(p, s + 0.5 * h * k2, u, w)
        k4 = _rhs(p, s + h * k3, u, w)
        s = s + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
        y = s[:, order]
        in_tube &= bool(((y >= t_lo[rows]) & (y <= t_hi[rows])).all())
    y = s[:, order]
    in_end = bool(((y >= e_lo[rows]) & (y <= e_hi[rows])).all())
    return in_tube, in_end, (st, lo, hi)


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("scale", [0.01, 0.05])
def test_simulated_solutions_stay_in_the_enclosure(name: str, scale: float) -> None:
    in_tube, in_end, (st, lo, hi) = _containment(name, scale)
    assert st.ok.mean() > 0.9
    assert in_tube and in_end
    # not vacuous: the endpoint is a few times the start box at most
    growth = (st.end_hi - st.end_lo)[st.ok] / (hi - lo)[st.ok]
    assert np.median(growth) < 4


@pytest.mark.parametrize("name", list(CASES))
def test_a_shrunk_enclosure_fails_containment(name: str) -> None:
    in_tube, in_end, _ = _containment(name, 0.01, shrink=0.5)
    assert not in_tube and not in_end


def test_an_unmoving_coordinate_stays_exactly_in_its_cell() -> None:
    p = _problem("drift")
    lo, hi = np.array([[0.0, 0.1]]), np.array([[0.1, 0.2]])
    u_lo, u_hi = held_controls(p, lo, hi)
    v_lo, v_hi = variable_boxes(p, lo, hi)
    st = one_step(p, v_lo, v_hi, lo, hi, u_lo, u_hi, 0.05, 4)
    assert st.end_lo[0, 1] == 0.1 and st.end_hi[0, 1] == 0.2
    assert st.end_lo[0, 0] >= 0.0  # ẋ ≥ 0.4 > 0: the state only moves right


def test_sub_periods_cover_the_period_exactly() -> None:
    lo, hi, ts = sub_period_bounds(0.01, 7)
    assert ts[0] == 0.0 and ts[-1] == 0.01 and len(ts) == 8
    assert (lo > 0).all() and (lo <= hi).all()
    from fractions import Fraction

    for a, b, l_, h_ in zip(ts, ts[1:], lo, hi, strict=False):
        exact = Fraction(b) - Fraction(a)
        assert Fraction(float(l_)) <= exact <= Fraction(float(h_))


def test_an_enclosure_that_cannot_be_proved_is_flagged() -> None:
    p = _problem("leaky")
    lo, hi = np.array([[-1.0, -1.0]]), np.array([[1.0, 1.0]])
    u_lo, u_hi = held_controls(p, lo, hi)
    v_lo, v_hi = variable_boxes(p, lo, hi)
    st = one_step(p, v_lo, v_hi, lo, hi, u_lo, u_hi, 1e6, 1)  # absurd period: f(E) blows up
    assert not st.ok[0] and np.isinf(st.end_lo).all()
