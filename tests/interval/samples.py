"""Random batches of float64 intervals for the containment tests.

A batch mixes the cases where outward rounding is easy to get wrong: grid-sized widths
(~10⁻²), tiny widths (10⁻¹⁵..10⁻⁹, a few ulp), degenerate points ``lo == hi``, large
magnitudes (|x| ≈ 10³..10⁸), wide intervals, intervals touching 0 with either signed zero,
and intervals around *special points* (extrema, zeros, poles) that a test names, shifted by
a few ulp. Generation is driven by a numpy ``Generator`` whose seed hypothesis draws, so a
failure is reproducible from the seed in the report.
"""

from __future__ import annotations

from collections.abc import Sequence

import mpmath
import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]

_MAX = float(np.finfo(np.float64).max)

KINDS = ("grid", "tiny", "point", "large", "wide", "zero", "special")

_MP = mpmath.MPContext()
_MP.prec = 256


def pi_multiples(ks: Sequence[int], offset: float = 0.0, step: float = 0.5) -> list[float]:
    """The floats nearest to ``(offset + k·step)·π`` (computed at 256 bits, then rounded)."""
    return [float((_MP.mpf(offset) + k * _MP.mpf(step)) * _MP.pi) for k in ks]


def _ulp_shift(x: F64, k: NDArray[np.int64]) -> F64:
    """``x`` moved by ``k`` ulps (elementwise, |k| small)."""
    out = x.copy()
    for _ in range(int(np.abs(k).max(initial=0))):
        move = k != 0
        out = np.where(move & (k > 0), np.nextafter(out, np.inf), out)
        out = np.where(move & (k < 0), np.nextafter(out, -np.inf), out)
        k = k - np.sign(k)
    return out


def _widths(rng: np.random.Generator, n: int, kind: str) -> F64:
    if kind == "grid":
        return 10.0 ** rng.uniform(-3.0, -1.5, n)
    if kind == "tiny":
        return 10.0 ** rng.uniform(-15.0, -9.0, n)
    if kind == "wide":
        return 10.0 ** rng.uniform(0.0, 2.0, n)
    # large-magnitude and special intervals: a mixture of all widths, points included
    choice = rng.integers(0, 5, n)
    w = np.select(
        [choice == 0, choice == 1, choice == 2, choice == 3],
        [
            np.zeros(n),
            10.0 ** rng.uniform(-15, -9, n),
            10.0 ** rng.uniform(-6, -1.5, n),
            10.0 ** rng.uniform(-1, 1, n),
        ],
        default=np.zeros(n),
    )
    return w


def _zero_touching(rng: np.random.Generator, n: int, scale: float) -> tuple[F64, F64]:
    w = scale * 10.0 ** rng.uniform(-6.0, 0.0, n)
    w2 = scale * 10.0 ** rng.uniform(-6.0, 0.0, n)
    form = rng.integers(0, 8, n)
    lo = np.select(
        [form == 0, form == 1, form == 2, form == 3, form == 4, form == 5, form == 6],
        [np.full(n, -0.0), -w, np.zeros(n), -w, np.full(n, -0.0), np.full(n, -0.0), -w],
        default=np.zeros(n),
    )
    hi = np.select(
        [form == 0, form == 1, form == 2, form == 3, form == 4, form == 5, form == 6],
        [w, np.full(n, -0.0), w, np.zeros(n), np.zeros(n), np.full(n, -0.0), w2],
        default=np.zeros(n),
    )
    return lo, hi


def interval_batch(
    rng: np.random.Generator,
    n: int,
    *,
    scale: float = 10.0,
    specials: Sequence[float] = (),
    kinds: Sequence[str] = KINDS,
) -> tuple[F64, F64]:
    """``n`` intervals ``[lo, hi]`` (finite, ``lo <= hi``), each of a randomly chosen kind.

    ``scale`` bounds the centres of the ordinary kinds; ``specials`` are points (already
    floats) around which the ``special`` kind places intervals."""
    kinds = [k for k in kinds if k != "special" or specials]
    kind = rng.choice(np.array(kinds), n)
    lo = np.empty(n)
    hi = np.empty(n)
    for k in set(kind.tolist()):
        m = kind == k
        cnt = int(m.sum())
        if k == "zero":
            lo[m], hi[m] = _zero_touching(rng, cnt, min(scale, 1.0))
            continue
        if k == "large":
            c = rng.choice([-1.0, 1.0], cnt) * 10.0 ** rng.uniform(3.0, 8.0, cnt)
        elif k == "special":
            c = rng.choice(np.asarray(specials, dtype=np.float64), cnt)
            c = _ulp_shift(c, rng.integers(-3, 4, cnt))
        else:
            c = rng.uniform(-scale, scale, cnt)
        w = np.zeros(cnt) if k == "point" else _widths(rng, cnt, k)
        side = rng.uniform(0.0, 1.0, cnt)  # where the centre sits inside the interval
        a = c - side * w
        b = c + (1.0 - side) * w
        lo[m] = np.minimum(a, b)
        hi[m] = np.maximum(a, b)
    # shifts and widths near the largest float may overflow: keep every bound finite
    return np.clip(lo, -_MAX, _MAX), np.clip(hi, -_MAX, _MAX)


def points_inside(rng: np.random.Generator, lo: F64, hi: F64, k: int) -> F64:
    """Shape ``(n, k + 2)``: both endpoints and ``k`` random floats of each interval."""
    u = rng.uniform(0.0, 1.0, (lo.size, k))
    with np.errstate(over="ignore", invalid="ignore"):
        p = lo[:, None] + u * (hi - lo)[:, None]
        # hi − lo can overflow for huge intervals: fall back to a convex combination
        p = np.where(np.isfinite(p), p, (1.0 - u) * lo[:, None] + u * hi[:, None])
    p = np.clip(p, lo[:, None], hi[:, None])
    return np.concatenate([lo[:, None], p, hi[:, None]], axis=1)


def box_batch(rng: np.random.Generator, n: int, *, scale: float = 3.0) -> tuple[F64, F64]:
    """Intervals for the compiler's input boxes: mostly moderate (|x| ≲ scale), some tiny,
    some points, a few large or touching zero."""
    return interval_batch(
        rng, n, scale=scale, kinds=("grid", "grid", "tiny", "point", "wide", "zero", "large")
    )
