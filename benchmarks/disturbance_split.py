"""Splitting the disturbances in the refinement (``check --split-disturbances``), on a 5-D
candidate whose policy reads κ (the shipped ``certificates/dynamic-5d/candidate.json`` by
default).

The dynamic row's policy reads the path curvature κ ∈ W, which f reads too. A leaf's Lie bound
then keeps a part that no halving of the *state* box removes: the policy's relaxation over W
(CROWN's gap over the κ input), and, in interval arithmetic, the lost correlation of κ's two
paths into L_f B. Three measurements on one seeded sample of boundary cells (the sample
``benchmarks/dynamic5.py --candidate`` draws), each with the default leaf budget and one core:

* ``widths``: on small leaves centred on points of {B = 0}, the affine Lie bound's median
  lower bound and width, and the median width of the policy's relaxation gap per control,
  with W whole, halved, and — a diagnostic, not a sound check of the claim — one point
  (κ = 0); beside them the sampled minimum of L_f B over the leaf and W;
* ``settings``: the sample's ε and time for each split (``all``, ``cyclic``), Lie bound
  (``interval``, ``affine``) and ``split_disturbances`` (off, on);
* ``kappa_point``: the same sample with W replaced by the point κ = 0, for the split and bound
  the shipped certificate uses: how much of ε is W's doing at all (again a diagnostic).

Prints tables and writes ``benchmarks/results/disturbance_split.json``. Run with the machine's
load (``uptime``) recorded beside it: every time here is wall time.
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
OUT = ROOT / "benchmarks" / "results" / "disturbance_split.json"
CANDIDATE = ROOT / "certificates" / "dynamic-5d" / "candidate.json"

SETTINGS = [
    ("all", "interval", False),
    ("all", "interval", True),
    ("all", "affine", False),
    ("all", "affine", True),
    ("cyclic", "interval", False),
    ("cyclic", "interval", True),
    ("cyclic", "affine", False),
    ("cyclic", "affine", True),
]
LEAF_FRACTIONS = (0.25, 0.125, 0.0625)  # leaf edge, in base cells


def _with_w(raw: dict[str, Any], lo: float, hi: float) -> Any:
    from abfcert.check.problem import compile_candidate
    from abfcert.schema import load_candidate

    r = json.loads(json.dumps(raw))
    w = r["system"]["disturbances"][0]
    w["lo"], w["hi"] = lo, hi
    return compile_candidate(load_candidate(json.dumps(r).encode()))


def zero_leaves(p: Any, grid: Any, x: np.ndarray, frac: float) -> tuple[np.ndarray, np.ndarray]:
    """Variable boxes centred on the points x, ``frac`` of a base cell along each domain
    dimension and the whole box of every other variable."""
    cw = (np.asarray(p.domain_hi) - p.domain_lo) / np.asarray(grid.shape)
    lo = np.tile(p.var_lo, (x.shape[0], 1)).astype(float)
    hi = np.tile(p.var_hi, (x.shape[0], 1)).astype(float)
    for i, c in enumerate(p.dim_columns):
        lo[:, c] = x[:, i] - frac * cw[i] / 2
        hi[:, c] = x[:, i] + frac * cw[i] / 2
    return lo, hi


def _policy_form(p: Any, lo: np.ndarray, hi: np.ndarray) -> Any:
    """The policy network's CROWN form over the variable boxes (its gap is the relaxation's)."""
    from abfcert.check.lie_form import _crown_form, _normalised
    from abfcert.interval import affine_form as af
    from abfcert.interval.crown import output_linear_bounds

    pol = p.policy
    b_lo, b_hi = pol.normaliser.boxes(lo, hi)
    x = _normalised(af.from_box(lo, hi), pol.normaliser)
    return _crown_form(x, output_linear_bounds(pol.crown, b_lo, b_hi), b_lo, b_hi)


def widths(p: Any, grid: Any, zero_points: np.ndarray, raw: dict[str, Any]) -> list[dict[str, Any]]:
    from abfcert.check.lie_form import lie_bounds
    from abfcert.check.witness import lie_points

    k = p.disturbance_columns[0]
    w_lo, w_hi = float(p.var_lo[k]), float(p.var_hi[k])
    x = zero_points[:300]
    rows = []
    for frac in LEAF_FRACTIONS:
        lo, hi = zero_leaves(p, grid, x, frac)
        rng = np.random.default_rng(1)
        smin = np.full(x.shape[0], np.inf)
        for _ in range(64):
            pt = lo + rng.uniform(size=lo.shape) * (hi - lo)
            smin = np.minimum(smin, lie_points(p, pt[:, list(p.dim_columns)], pt))
        for label, a, b in (("W", w_lo, w_hi), ("half of W", 0.5 * (w_lo + w_hi), w_hi)):
            lo[:, k], hi[:, k] = a, b
            f_lo, f_hi = lie_bounds(p, lo, hi)
            y = _policy_form(p, lo, hi)
            rows.append(_width_row(frac, label, f_lo, f_hi, y.e.hi - y.e.lo, smin))
        q = _with_w(raw, 0.0, 0.0)  # the diagnostic point κ = 0
        lo[:, k], hi[:, k] = 0.0, 0.0
        f_lo, f_hi = lie_bounds(q, lo, hi)
        y = _policy_form(q, lo, hi)
        rows.append(_width_row(frac, "κ = 0 (diagnostic)", f_lo, f_hi, y.e.hi - y.e.lo, smin))
    return rows


def _width_row(
    frac: float, w: str, f_lo: np.ndarray, f_hi: np.ndarray, gap: np.ndarray, smin: np.ndarray
) -> dict[str, Any]:
    return {
        "leaf_edge_cells": frac,
        "w": w,
        "affine_lower_median": round(float(np.median(f_lo)), 3),
        "affine_width_median": round(float(np.median(f_hi - f_lo)), 3),
        "affine_lower_positive_share": round(float((f_lo > 0).mean()), 3),
        "policy_gap_width_median": [round(float(v), 4) for v in np.median(gap, axis=0)],
        "sampled_min_median_over_leaf_and_W": round(float(np.median(smin)), 3),
    }


def _refined(p: Any, grid: Any, s: Any, pick: np.ndarray, zero: np.ndarray) -> dict[str, Any]:
    from dynamic5 import _epsilon

    from abfcert.check.cells import CERTIFIED, VIOLATION, refine_cells

    t = time.perf_counter()
    r = refine_cells(p, grid, s, pick, s.max_leaves_per_cell)
    dt = time.perf_counter() - t
    ok = r.status == CERTIFIED
    return {
        "epsilon": _epsilon(ok, zero),
        "certified": int(ok.sum()),
        "violation": int((r.status == VIOLATION).sum()),
        "leaves": int(r.leaves.sum()),
        "seconds": round(dt, 1),
    }


def boundary_sample(
    candidate: Path, n: int, s0: Any
) -> tuple[Any, Any, np.ndarray, np.ndarray, np.ndarray]:
    """The candidate's problem and grid, points of its zero level, a seeded sample of n of
    its boundary cells (the draws of ``dynamic5.py --candidate``, so the sample is its) and
    which of them hold a proven zero."""
    from dynamic5 import _zero_level

    from abfcert.check.classify import classify
    from abfcert.check.grid import Grid
    from abfcert.check.problem import compile_candidate
    from abfcert.check.status import BOUNDARY
    from abfcert.check.zeros import proven_zeros
    from abfcert.schema import load_candidate

    cand = load_candidate(candidate.read_bytes())
    p = compile_candidate(cand)
    grid = Grid.build(cand.domain.lo, cand.domain.hi, cand.grid.cells)
    rng = np.random.default_rng(0)
    x = _zero_level(p, rng)
    status, _, _ = classify(p, grid, s0, np.arange(grid.n_cells, dtype=np.int64))
    boundary = np.nonzero(status == BOUNDARY)[0]
    pick = np.sort(rng.choice(boundary, size=min(n, boundary.size), replace=False))
    zero, _ = proven_zeros(p, *grid.boxes(pick))
    return p, grid, x, pick, zero


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--candidate", type=Path, default=CANDIDATE)
    ap.add_argument("--sample", type=int, default=600)
    ap.add_argument("--out", type=Path, default=OUT)
    a = ap.parse_args()

    from abfcert.check.settings import Settings

    raw = json.loads(a.candidate.read_bytes())
    s0 = Settings(workers=1)
    p, grid, x, pick, zero = boundary_sample(a.candidate, a.sample, s0)

    out: dict[str, Any] = {
        "candidate": str(
            a.candidate.relative_to(ROOT) if a.candidate.is_absolute() else a.candidate
        ),
        "sample": int(pick.size),
        "leaf_budget": s0.max_leaves_per_cell,
        "load_before": os.getloadavg()[0],
        "widths": widths(p, grid, x, raw),
    }
    print(
        f"{'leaf':>6}  {'W':<20}{'lower':>8}{'width':>8}{'>0':>7}  {'policy gap':<18}{'sampled min':>12}"
    )
    for r in out["widths"]:
        print(
            f"{r['leaf_edge_cells']:>6}  {r['w']:<20}{r['affine_lower_median']:>8}"
            f"{r['affine_width_median']:>8}{r['affine_lower_positive_share']:>7}  "
            f"{r['policy_gap_width_median']!s:<18}{r['sampled_min_median_over_leaf_and_W']:>12}"
        )
    rows = []
    print(f"\n{'split':<8}{'Lie bound':<10}{'W split':<9}{'ε':>8}{'leaves':>10}{'seconds':>9}")
    for split, lie, sd in SETTINGS:
        s = replace(s0, split=split, lie_bound=lie, split_disturbances=sd)  # type: ignore[arg-type]
        r = {
            "split": split,
            "lie_bound": lie,
            "split_disturbances": sd,
            **_refined(p, grid, s, pick, zero),
        }
        rows.append(r)
        print(
            f"{split:<8}{lie:<10}{'yes' if sd else 'no':<9}{100 * r['epsilon']:>7.1f}%"
            f"{r['leaves']:>10,}{r['seconds']:>9}"
        )
    out["settings"] = rows
    q = _with_w(raw, 0.0, 0.0)
    point = []
    for lie in ("interval", "affine"):
        r = {
            "split": "all",
            "lie_bound": lie,
            **_refined(q, grid, replace(s0, lie_bound=lie), pick, zero),
        }
        point.append(r)
        print(f"κ = 0 (diagnostic), all, {lie}: ε {100 * r['epsilon']:.1f} %, {r['seconds']} s")
    out["kappa_point"] = point
    out["load_after"] = os.getloadavg()[0]
    a.out.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
