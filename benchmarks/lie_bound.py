"""The Lie bound on a 5-D candidate: the interval dot product against its affine-arithmetic form
(``check --lie-bound affine``, :mod:`abfcert.check.lie_form`).

* ``widths``: boundary leaves of the candidate (base cells where B's bounds straddle 0, then
  one random child per halving level): the median width of the interval bound of L_f B, of the
  affine form's, and of the sampled range of L_f B (300 points × 3 curvatures a leaf), and the
  share of leaves whose lower bound is positive under each (the intersection is what the
  checker uses), with the seconds per 256 leaves.
* ``refined``: a seeded sample of the certificate's boundary cells re-run with the default
  per-cell budget under both settings: certified (and of those, with a proven zero),
  undecided, proven violations, ε over the sample as the certificate counts it, leaves, time.
* ``policy_exact`` (an unsound diagnostic, never a bound): the same sample with the policy
  replaced by its CROWN mid-plane (the relaxation gap dropped), to show how much of what is
  left is the policy's relaxation.

Prints tables and writes ``benchmarks/results/lie_bound.json``. One worker; wall times.
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import base64  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "lie_bound.json"
FIVE_D = ROOT / "certificates" / "dynamic-5d"


def _point_lie(p: Any, x: np.ndarray, kappa: float) -> np.ndarray:
    """Float L_f B at the points, κ fixed (the witness search's own evaluation)."""
    from abfcert.check.witness import lie_points

    fixed = np.broadcast_to(p.var_lo, (x.shape[0], p.var_lo.size)).copy()
    fixed[:, list(p.disturbance_columns)] = kappa
    return lie_points(p, x, fixed)  # type: ignore[no-any-return]


def widths(p: Any, n: int, levels: int, seed: int) -> list[dict[str, Any]]:
    from abfcert.check import lie_form
    from abfcert.check.bounds import leaf_bounds, value_bounds, variable_boxes

    rng = np.random.default_rng(seed)
    c = p.candidate
    lo_d, hi_d, cells = np.array(c.domain.lo), np.array(c.domain.hi), np.array(c.grid.cells)
    w = (hi_d - lo_d) / cells
    idx = rng.integers(0, cells, size=(40 * n, lo_d.size))
    lo = lo_d + idx * w
    hi = lo + w
    b_lo, b_hi = value_bounds(p, lo, hi)
    keep = np.nonzero((b_lo < 0) & (b_hi > 0))[0][:n]
    lo, hi = lo[keep], hi[keep]
    rows = []
    for level in range(levels + 1):
        if level:
            mid = 0.5 * (lo + hi)
            pick = rng.integers(0, 2, size=lo.shape).astype(bool)
            lo, hi = np.where(pick, mid, lo), np.where(pick, hi, mid)
        t = time.perf_counter()
        lb = leaf_bounds(p, lo, hi)
        t_iv = time.perf_counter() - t
        v_lo, v_hi = variable_boxes(p, lo, hi)
        t = time.perf_counter()
        form = lie_form.lie_bounds(p, v_lo, v_hi)
        t_form = time.perf_counter() - t
        assert form is not None
        true = np.empty((lo.shape[0], 2))
        for i in range(lo.shape[0]):
            x = lo[i] + (hi[i] - lo[i]) * rng.random((300, lo.shape[1]))
            v = np.concatenate([_point_lie(p, x, k) for k in (-0.02, 0.0, 0.02)])
            true[i] = v.min(), v.max()
        both = np.maximum(lb.lie_lo, form[0])
        rows.append(
            {
                "level": level,
                "leaves": int(lo.shape[0]),
                "median_width_interval": float(np.median(lb.lie_hi - lb.lie_lo)),
                "median_width_affine": float(np.median(form[1] - form[0])),
                "median_width_sampled": float(np.median(true[:, 1] - true[:, 0])),
                "positive_interval": float((lb.lie_lo > 0).mean()),
                "positive_affine": float((form[0] > 0).mean()),
                "positive_both": float((both > 0).mean()),
                "positive_sampled_min": float((true[:, 0] > 0).mean()),
                "seconds_per_256_interval": t_iv * 256 / lo.shape[0],
                "seconds_per_256_affine": t_form * 256 / lo.shape[0],
                "contained": bool((form[0] <= true[:, 0]).all() and (form[1] >= true[:, 1]).all()),
            }
        )
    return rows


def refined(p: Any, cand: Any, cert: Path, n: int, lie: str) -> dict[str, Any]:
    from abfcert.check.cells import check_chunk, refine_cells
    from abfcert.check.decisions import decode_decisions
    from abfcert.check.grid import Grid
    from abfcert.check.recheck_sample import sample_cells
    from abfcert.check.settings import Settings
    from abfcert.check.status import CERTIFIED, UNDECIDED, VIOLATION
    from abfcert.check.zeros import proven_zeros
    from abfcert.schema import certificate as cm

    grid = Grid.build(cand.domain.lo, cand.domain.hi, cand.grid.cells)
    stmt = json.loads(base64.b64decode(json.loads(cert.read_bytes())["payload"]))
    pred = cm.Predicate.model_validate(stmt["predicate"])
    cells = sample_cells(decode_decisions(pred.decisions, grid.n_cells), n, 0)
    s = Settings(workers=1, lie_bound=lie)  # type: ignore[arg-type]
    t = time.perf_counter()
    status = check_chunk(p, grid, s, cells).status.copy()
    open_ = np.nonzero(status == UNDECIDED)[0]
    leaves = 0
    if open_.size:
        r = refine_cells(p, grid, s, cells[open_], s.max_leaves_per_cell)
        status[open_] = r.status
        leaves = int(r.leaves.sum())
    zero, _ = proven_zeros(p, *grid.boxes(cells))
    open_n = int(((status == UNDECIDED) | (status == VIOLATION)).sum())
    with_zero = int(((status == CERTIFIED) & zero).sum())
    return {
        "lie_bound": lie,
        "cells": int(cells.size),
        "certified_with_zero": with_zero,
        "epsilon": open_n / max(1, open_n + with_zero),  # the certificate's ε over the sample
        "certified": int((status == CERTIFIED).sum()),
        "undecided": int((status == UNDECIDED).sum()),
        "violation": int((status == VIOLATION).sum()),
        "leaves": leaves,
        "seconds": time.perf_counter() - t,
    }


def _exact_policy() -> Any:
    """Unsound diagnostic: the CROWN mid-plane of the policy without its relaxation gap."""
    from abfcert.check import lie_form
    from abfcert.interval import affine_form as af
    from abfcert.interval.core import Interval

    real = lie_form._crown_form

    def mid_plane(*a: Any) -> Any:
        y = real(*a)
        z = np.zeros_like(y.c)
        return af.Form(y.c, y.a, Interval(z, z))

    lie_form._crown_form = mid_plane  # type: ignore[assignment]
    return real


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--candidate", type=Path, default=FIVE_D / "candidate.json")
    ap.add_argument("--certificate", type=Path, default=FIVE_D / "interval.cert.json")
    ap.add_argument("--leaves", type=int, default=200, help="leaves a level (widths)")
    ap.add_argument("--levels", type=int, default=3)
    ap.add_argument("--cells", type=int, default=100, help="certificate cells re-run")
    args = ap.parse_args()

    from abfcert.check.problem import compile_candidate
    from abfcert.schema import load_candidate

    cand = load_candidate(args.candidate.read_bytes())
    p = compile_candidate(cand)
    result: dict[str, Any] = {"candidate": str(args.candidate.relative_to(ROOT))}
    result["widths"] = widths(p, args.leaves, args.levels, seed=1)
    print(
        "level  width: interval  affine  sampled | lower > 0: interval  affine  both  "
        "(sampled min > 0) | s/256 leaves: interval  affine"
    )
    for r in result["widths"]:
        print(
            f"{r['level']:>5}  {r['median_width_interval']:>15.3f} {r['median_width_affine']:>7.3f}"
            f" {r['median_width_sampled']:>8.3f} | {r['positive_interval']:>17.3f}"
            f" {r['positive_affine']:>7.3f} {r['positive_both']:>5.3f}"
            f"  ({r['positive_sampled_min']:.3f}) | {r['seconds_per_256_interval']:>21.3f}"
            f" {r['seconds_per_256_affine']:>7.3f}"
        )
    result["refined"] = [
        refined(p, cand, args.certificate, args.cells, m) for m in ("interval", "affine")
    ]
    _exact_policy()
    result["policy_exact"] = refined(p, cand, args.certificate, args.cells, "affine")
    print(
        "\nrefined sample (default budget)  certified (with a zero)  undecided  violation  ε"
        "       leaves  seconds"
    )
    for r in [*result["refined"], {**result["policy_exact"], "lie_bound": "affine, exact policy*"}]:
        print(
            f"{r['lie_bound']:<32} {r['certified']:>9} ({r['certified_with_zero']:>4})"
            f" {r['undecided']:>10} {r['violation']:>10} {100 * r['epsilon']:>5.1f} %"
            f" {r['leaves']:>7} {r['seconds']:>8.1f}"
        )
    print("* unsound diagnostic: the policy as its CROWN mid-plane, the relaxation gap dropped")
    result["load"] = os.getloadavg()
    OUT.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {OUT.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
