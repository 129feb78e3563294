"""Sound network bounds at the paper's sizes: throughput, rounding overhead, tightness.

(a) The sound IBP pass over all 742,500 cells of a 150 × 150 × 33 grid: barrier value, its
    gradient, and the controller output (seeded random networks: barrier 3→256 tanh→1 with
    first-layer weight scales 2 and 5, controller 3→128→128→2 ReLU, Kaiming), timed against the
    same pass without outward rounding: `rounding_overhead` against the same in-place code
    (the rounding alone), `rounding_overhead_vs_plain` against a plain one-array-per-operation
    version (the baseline of the first measurements).
(b) The sound tight methods on a sample of cells: Taylor-1 gradient, mean-value value bound,
    CROWN controller bound, each width divided by a sampled estimate of the true range
    (a 12³ grid of points per cell, corners included, so the estimate is from inside).

Prints a table and writes benchmarks/results/bounds_throughput.json. One BLAS thread, and the
allocator settings the checker uses (abfcert.interval.allocator; `--default-allocator` to
compare).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

from abfcert.interval.allocator import keep_freed_memory
from abfcert.interval.batching import map_fixed_batches
from abfcert.interval.crown import CrownModel, output_bounds
from abfcert.interval.mlp import (
    build_network,
    forward_point,
    gradient_point,
    preactivation_bounds,
    value_and_jacobian_bounds,
)
from abfcert.interval.taylor import (
    TaylorModel,
    value_and_gradient_bounds,
    value_bounds_mean_value,
)

OUT = Path(__file__).resolve().parent / "results" / "bounds_throughput.json"
LO = np.array([-3.0, -1.0, 24.0])
HI = np.array([3.0, 1.0, 36.0])
SHAPE = (150, 150, 33)


def networks(scale: float, seed: int = 0):  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    barrier = build_network(
        [
            (rng.normal(0, scale, (256, 3)), rng.normal(0, 1, 256), "tanh"),
            (rng.normal(0, 1 / 16, (1, 256)), np.array([0.1]), "identity"),
        ]
    )
    k = lambda o, i: rng.normal(0, np.sqrt(2 / i), (o, i))  # noqa: E731
    ctrl = build_network(
        [
            (k(128, 3), np.zeros(128), "relu"),
            (k(128, 128), np.zeros(128), "relu"),
            (k(2, 128), np.zeros(2), "identity"),
        ]
    )
    return barrier, ctrl


def grid_boxes(idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cells in network coordinates [−1, 1]³."""
    multi = np.stack(np.unravel_index(idx, SHAPE), axis=1)
    n = np.array(SHAPE)
    lo = -1.0 + 2.0 * multi / n
    hi = -1.0 + 2.0 * (multi + 1) / n
    return lo, hi


def ibp_pass(barrier, ctrl, lo, hi):  # type: ignore[no-untyped-def]
    b_lo, b_hi, g_lo, g_hi = value_and_jacobian_bounds(barrier, lo, hi)
    c = preactivation_bounds(ctrl, lo, hi)[-1]
    return b_lo, b_hi, g_lo[:, 0], g_hi[:, 0], c[0], c[1]


def naive_pass_for(barrier, ctrl):  # type: ignore[no-untyped-def]
    """The same IBP without any outward rounding (for the overhead ratio only), written in
    the same in-place style as the sound code, with its constants prepared once as the sound
    code's are, so that the ratio measures the rounding alone."""

    def consts(w, b):  # type: ignore[no-untyped-def]
        return np.ascontiguousarray(0.5 * w.T), np.ascontiguousarray(0.5 * np.abs(w.T)), b

    l1, l2 = barrier.layers
    k1, k2 = consts(l1.weight, l1.bias), consts(l2.weight, l2.bias)
    kg = consts((l1.weight * l2.weight[0][:, None]).T, 0.0)  # ∇B = σ′(z) · (W2ᵀ ⊙ W1)
    kc = [
        (consts(layer.weight, layer.bias), layer.activation.name == "relu") for layer in ctrl.layers
    ]

    def affine(k, lo, hi):  # type: ignore[no-untyped-def]
        half, abs_half, bias = k
        c = (lo + hi) @ half
        c += bias
        r = (hi - lo) @ abs_half
        out_lo = c - r
        c += r
        return out_lo, c

    def run(_barrier, _ctrl, lo, hi):  # type: ignore[no-untyped-def]
        zl, zh = affine(k1, lo, hi)
        tl, th = np.tanh(zl), np.tanh(zh)
        b_lo, b_hi = affine(k2, tl, th)
        big = np.abs(tl)
        np.maximum(big, np.abs(th), out=big)
        small = np.negative(th)
        np.maximum(small, tl, out=small)
        np.maximum(small, 0.0, out=small)
        big *= big
        np.subtract(1.0, big, out=big)
        small *= small
        np.subtract(1.0, small, out=small)
        g_lo, g_hi = affine(kg, big, small)
        h_lo, h_hi = lo, hi
        for k, relu in kc:
            h_lo, h_hi = affine(k, h_lo, h_hi)
            if relu:
                h_lo, h_hi = np.maximum(h_lo, 0), np.maximum(h_hi, 0)
        return b_lo, b_hi, g_lo, g_hi, h_lo, h_hi

    return run


def plain_pass(barrier, ctrl, lo, hi):  # type: ignore[no-untyped-def]
    """The same IBP without rounding, written plainly (one new array per operation): the
    baseline of the first measurements, kept for comparison."""
    l1, l2 = barrier.layers
    m, r = 0.5 * (lo + hi), 0.5 * (hi - lo)
    zc = m @ l1.weight.T + l1.bias
    zr = r @ np.abs(l1.weight).T
    tl, th = np.tanh(zc - zr), np.tanh(zc + zr)
    hc, hr = 0.5 * (tl + th), 0.5 * (th - tl)
    bc = hc @ l2.weight.T + l2.bias
    br = hr @ np.abs(l2.weight).T
    big = np.maximum(-tl, th)
    small = np.maximum(np.maximum(tl, -th), 0)
    dl, dh = 1 - big**2, 1 - small**2
    mm = l1.weight * l2.weight[0][:, None]
    gc = 0.5 * (dl + dh) @ mm
    gr = 0.5 * (dh - dl) @ np.abs(mm)
    h_lo, h_hi = lo, hi
    for layer in ctrl.layers:
        c_, r_ = 0.5 * (h_lo + h_hi), 0.5 * (h_hi - h_lo)
        zc2 = c_ @ layer.weight.T + layer.bias
        zr2 = r_ @ np.abs(layer.weight).T
        h_lo, h_hi = zc2 - zr2, zc2 + zr2
        if layer.activation.name == "relu":
            h_lo, h_hi = np.maximum(h_lo, 0), np.maximum(h_hi, 0)
    return bc - br, bc + br, gc - gr, gc + gr, h_lo, h_hi


def timed(fn, barrier, ctrl, total: int, chunk: int = 8192) -> float:  # type: ignore[no-untyped-def]
    t = time.process_time()
    for start in range(0, total, chunk):
        lo, hi = grid_boxes(np.arange(start, min(start + chunk, total)))
        map_fixed_batches(lambda a, b: fn(barrier, ctrl, a, b), [lo, hi])
    return time.process_time() - t


def true_ranges(barrier, ctrl, lo, hi, k: int = 12):  # type: ignore[no-untyped-def]
    g = np.linspace(0, 1, k)
    pts = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    out_b, out_g, out_c = [], [], []
    for i in range(lo.shape[0]):
        x = lo[i] + pts * (hi[i] - lo[i])
        b = forward_point(barrier, x)[:, 0]
        gr = gradient_point(barrier, x)[:, 0, :]
        c = forward_point(ctrl, x)
        out_b.append(np.ptp(b))
        out_g.append(np.ptp(gr, axis=0))
        out_c.append(np.ptp(c, axis=0))
    return np.array(out_b), np.array(out_g), np.array(out_c)


def tightness(scale: float, sample: int, ratio_cells: int) -> dict[str, float]:
    barrier, ctrl = networks(scale)
    tm = TaylorModel.build(barrier)
    cm = CrownModel.build(ctrl)
    rng = np.random.default_rng(1)
    idx = np.sort(rng.choice(np.prod(SHAPE), sample, replace=False))
    lo, hi = grid_boxes(idx)
    t = time.process_time()
    v_lo, v_hi, g_lo, g_hi = map_fixed_batches(
        lambda a, b: value_and_gradient_bounds(tm, a, b), [lo, hi]
    )
    taylor_rate = sample / (time.process_time() - t)
    t = time.process_time()
    mv_lo, mv_hi = map_fixed_batches(lambda a, b: value_bounds_mean_value(tm, a, b), [lo, hi])
    mv_rate = sample / (time.process_time() - t)
    t = time.process_time()
    c_lo, c_hi = map_fixed_batches(lambda a, b: output_bounds(cm, a, b), [lo, hi])
    crown_rate = sample / (time.process_time() - t)
    tb, tg, tc = true_ranges(barrier, ctrl, lo[:ratio_cells], hi[:ratio_cells])
    n = ratio_cells
    eps = 1e-300
    return {
        "width_ratio_grad": float(np.mean((g_hi[:n] - g_lo[:n]) / np.maximum(tg, eps))),
        "width_ratio_value": float(np.mean((v_hi[:n] - v_lo[:n]) / np.maximum(tb, eps))),
        "width_ratio_value_cheap_mean_value": float(
            np.mean((mv_hi[:n] - mv_lo[:n]) / np.maximum(tb, eps))
        ),
        "width_ratio_controller": float(np.mean((c_hi[:n] - c_lo[:n]) / np.maximum(tc, eps))),
        "taylor_cells_per_second": float(taylor_rate),
        "mean_value_cells_per_second": float(mv_rate),
        "crown_cells_per_second": float(crown_rate),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=int(np.prod(SHAPE)), help="cells of pass (a)")
    ap.add_argument("--sample", type=int, default=10_000, help="cells for the tight methods")
    ap.add_argument(
        "--ratio-cells", type=int, default=1_000, help="cells with a sampled true range"
    )
    ap.add_argument(
        "--default-allocator", action="store_true", help="leave glibc's malloc settings alone"
    )
    args = ap.parse_args()
    tuned = False if args.default_allocator else keep_freed_memory()
    barrier, ctrl = networks(2.0)
    wall = time.perf_counter()
    sound = timed(ibp_pass, barrier, ctrl, args.cells)
    wall = time.perf_counter() - wall
    naive = timed(naive_pass_for(barrier, ctrl), barrier, ctrl, args.cells)
    plain = timed(plain_pass, barrier, ctrl, args.cells)
    t2 = tightness(2.0, args.sample, args.ratio_cells)
    t5 = tightness(5.0, args.sample, args.ratio_cells)
    res = {
        "cells": args.cells,
        "seconds": round(sound, 3),
        "wall_seconds": round(wall, 3),
        "cells_per_second": round(args.cells / sound),
        "naive_seconds": round(naive, 3),
        "rounding_overhead": round(sound / naive, 3),
        "plain_seconds": round(plain, 3),
        "rounding_overhead_vs_plain": round(sound / plain, 3),
        **{k: round(v, 4) for k, v in t2.items()},
        "scale_5": {k: round(v, 4) for k, v in t5.items()},
        "sample_cells": args.sample,
        "ratio_cells": args.ratio_cells,
        "allocator": "glibc, freed memory kept (as the checker)" if tuned else "default",
        "timing": "CPU seconds of one process (time.process_time), one BLAS thread",
        "load_average_1min": os.getloadavg()[0],
        "machine": f"{platform.machine()} {os.cpu_count()} cpus, python {platform.python_version()}, numpy {np.__version__}",
    }
    print(f"{'quantity':40s} {'scale 2':>14s} {'scale 5':>14s}")
    for k in (
        "cells",
        "seconds",
        "cells_per_second",
        "rounding_overhead",
        "rounding_overhead_vs_plain",
    ):
        print(f"{k:40s} {res[k]!s:>14s}")
    for k, v in t2.items():
        print(f"{k:40s} {v:14.4g} {t5[k]:14.4g}")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(res, indent=2) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
