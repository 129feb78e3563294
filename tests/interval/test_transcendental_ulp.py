"""Regression: numpy's float64 transcendentals against mpmath at 113 bits.

The interval layer widens every library transcendental by ``|r|·TRANSCENDENTAL_REL + FLOOR``
(softplus: ``(|r| + 1)·TRANSCENDENTAL_REL``), i.e. it *assumes* numpy is accurate to 256 ulp.
That is a property of the numpy build and the CPU (SIMD kernels differ between machines), so
it is measured here on ≥ 100,000 points per function, through the code paths the checker
uses: large contiguous arrays, strided views and single-element calls (SIMD tails).
The maximum error in ulp is printed; the test fails if any error exceeds the assumed slack.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from mpmath import libmp

from abfcert.interval import rounding

from .samples import F64, pi_multiples

N_POINTS = 100_000
N_SCALAR = 2_000
PREC = 113
_RN = libmp.round_nearest
_F = libmp.round_floor
_C = libmp.round_ceiling

pytestmark = [pytest.mark.slow, pytest.mark.filterwarnings("ignore::RuntimeWarning")]


def _signed_logs(rng: np.random.Generator, n: int, lo: float, hi: float) -> F64:
    return rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(lo, hi, n)


def _mix(rng: np.random.Generator, parts: list[F64]) -> F64:
    x = np.concatenate(parts)
    rng.shuffle(x)
    return x[:N_POINTS]


def _near(xs: list[float], rng: np.random.Generator) -> F64:
    """The floats nearest to special reals and their few-ulp neighbours."""
    c = np.array(xs)
    k = rng.integers(-2, 3, c.size)
    return np.where(k > 0, np.nextafter(c, np.inf), np.where(k < 0, np.nextafter(c, -np.inf), c))


def _trig_points(rng: np.random.Generator, offset: float) -> F64:
    ks = [int(k) for k in 10.0 ** rng.uniform(0, 11.5, 15_000)] + list(range(-2000, 2000))
    return _mix(
        rng,
        [
            rng.uniform(-10, 10, 40_000),
            _signed_logs(rng, 30_000, -300, 12),  # up to 10¹², past the code's 2⁴⁰ cut-off
            _near(pi_multiples(ks, offset, 0.5), rng),  # zeros, extrema and poles
            _signed_logs(rng, 20_000, 0, 12.0),
        ],
    )


def _points(name: str, rng: np.random.Generator) -> F64 | tuple[F64, F64]:
    if name == "exp":
        return _mix(rng, [rng.uniform(-745.2, 709.7, 60_000), _signed_logs(rng, 40_000, -20, 2.8)])
    if name == "tanh":
        return _mix(rng, [rng.uniform(-20, 20, 50_000), _signed_logs(rng, 50_000, -300, 1.5)])
    if name in ("sin", "cos", "tan"):
        return _trig_points(rng, 0.0)
    if name == "atan":
        return _mix(rng, [rng.uniform(-4, 4, 40_000), _signed_logs(rng, 60_000, -300, 300)])
    if name == "arctan2":
        y = _mix(rng, [_signed_logs(rng, 70_000, -30, 30), rng.uniform(-2, 2, 30_000)])
        x = _mix(rng, [_signed_logs(rng, 70_000, -30, 30), rng.uniform(-2, 2, 30_000)])
        zero = rng.uniform(size=N_POINTS) < 0.01
        return np.where(zero, rng.choice([0.0, -0.0], N_POINTS), y), x
    if name == "logaddexp":
        return _mix(rng, [rng.uniform(-800, 800, 50_000), _signed_logs(rng, 50_000, -300, 2.5)])
    raise KeyError(name)


def _mp_logaddexp0(x: Any) -> Any:
    """``log(1 + eˣ) = max(x, 0) + log(1 + e^{−|x|})`` at 113 bits (round to nearest)."""
    a = libmp.mpf_abs(x)
    wp = PREC + 128
    u = libmp.mpf_exp(libmp.mpf_neg(a), wp, _RN)
    if libmp.mpf_lt(u, libmp.from_man_exp(1, -60)):
        tail = libmp.mpf_sub(u, libmp.mpf_shift(libmp.mpf_mul(u, u, wp, _RN), -1), wp, _RN)
    else:
        tail = libmp.mpf_log(libmp.mpf_add(libmp.fone, u, wp, _RN), wp, _RN)
    return tail if x[0] else libmp.mpf_add(x, tail, PREC, _RN)


def _unary(fn: Callable[[Any, int, Any], Any]) -> Callable[[float], Any]:
    return lambda x: fn(libmp.from_float(x), PREC, _RN)


MP_FUNCS: dict[str, Callable[..., Any]] = {
    "exp": _unary(libmp.mpf_exp),
    "tanh": _unary(libmp.mpf_tanh),
    "sin": _unary(libmp.mpf_sin),
    "cos": _unary(libmp.mpf_cos),
    "tan": _unary(libmp.mpf_tan),
    "atan": _unary(libmp.mpf_atan),
    # called with |y|; _exact restores IEEE's odd symmetry in y (atan2(−0, x < 0) = −π; mpmath
    # has no −0). The interval code never relies on that sign: a box touching the cut
    # gets [−π, π].
    "arctan2": lambda y, x: libmp.mpf_atan2(libmp.from_float(y), libmp.from_float(x), PREC, _RN),
    "logaddexp": lambda x: _mp_logaddexp0(libmp.from_float(x)),
}

NP_FUNCS: dict[str, Callable[..., F64]] = {
    "exp": np.exp,
    "tanh": np.tanh,
    "sin": np.sin,
    "cos": np.cos,
    "tan": np.tan,
    "atan": np.arctan,
    "arctan2": np.arctan2,
    "logaddexp": lambda x: np.logaddexp(0.0, x),  # the form softplus uses
}


def _double_double(t: Any) -> tuple[float, float]:
    """``t ≈ hi + lo`` with ``hi`` the nearest float (±inf beyond the range)."""
    hi = libmp.to_float(t, rnd=_RN)
    if not np.isfinite(hi):
        return hi, 0.0
    return hi, libmp.to_float(libmp.mpf_sub(t, libmp.from_float(hi), PREC, _RN), rnd=_RN)


def _exact(name: str, args: tuple[F64, ...]) -> tuple[F64, F64]:
    fn = MP_FUNCS[name]
    odd = name == "arctan2"
    cols = [(np.abs(a) if odd and k == 0 else a).tolist() for k, a in enumerate(args)]
    t = np.array([_double_double(fn(*v)) for v in zip(*cols, strict=True)])
    sign = np.where(np.signbit(args[0]), -1.0, 1.0) if odd else 1.0
    return sign * t[:, 0], sign * t[:, 1]


def _slack(name: str, r: F64) -> F64:
    if name == "logaddexp":
        return (np.abs(r) + 1.0) * rounding.TRANSCENDENTAL_REL
    return np.abs(r) * rounding.TRANSCENDENTAL_REL + rounding.FLOOR


def _errors(r: F64, t_hi: F64, t_lo: F64) -> F64:
    """``|r − t|`` (r − t_hi is exact when the two are close, by Sterbenz)."""
    return np.abs((r - t_hi) - t_lo)


@pytest.mark.parametrize("name", sorted(MP_FUNCS))
def test_numpy_transcendental_within_assumed_slack(
    name: str, capsys: pytest.CaptureFixture[str]
) -> None:
    rng = np.random.default_rng(20240531)
    pts = _points(name, rng)
    args: tuple[F64, ...] = tuple(
        np.ascontiguousarray(a) for a in (pts if isinstance(pts, tuple) else (pts,))
    )
    assert args[0].size >= N_POINTS
    fn = NP_FUNCS[name]
    t_hi, t_lo = _exact(name, args)
    assert np.all(np.isfinite(t_hi))  # the domains above stay inside the float range

    results = {"contiguous": fn(*args)}
    strided = [np.repeat(a, 2)[::2] for a in args]  # the same values through a strided view
    results["strided"] = fn(*strided)
    scalar = np.array([fn(*(a[i] for a in args)) for i in range(N_SCALAR)])
    worst_ulp = 0.0
    for path, r in [*results.items(), ("scalar", scalar)]:
        n = r.size
        err = _errors(r, t_hi[:n], t_lo[:n])
        worst_ulp = max(worst_ulp, float(np.max(err / np.spacing(np.abs(t_hi[:n])))))
        bad = ~(err <= _slack(name, r))  # NaN counts as bad
        assert not bad.any(), (
            f"{name} ({path}): error beyond the assumed slack at {[a[:n][bad][:3] for a in args]}"
        )
    slack_ulp = rounding.TRANSCENDENTAL_REL / 2.0**-52
    with capsys.disabled():
        print(
            f"\n  {name:9s}: max error {worst_ulp:.3f} ulp over {args[0].size} points "
            f"(assumed slack {slack_ulp:.0f} ulp)"
        )
