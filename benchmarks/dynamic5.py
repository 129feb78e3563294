"""The checker at five dimensions (issue 13): how its cost grows, and where a learned 5-D
dynamic-bicycle barrier stands.

* ``scaling``: the n-D ball of ``tests/check/cases.py`` (ẋ_i = −x_i, plus a drift k = 2 on
  ẋ_0 for the leaking variant; B = 1 − |x|² on [−1.5, 1.5]^n) at n = 3, 4, 5 and three base
  resolutions each, every check in a fresh process (peak RSS is that process's): boundary
  cells, leaves examined, check seconds, peak RSS, and a least-squares line of seconds
  against boundary cells per (n, variant) with its R². The stable ball's check is
  classification plus one Lie bound per boundary cell; the drifting ball's adds the
  refinement and witness search of the leaking cells.
* ``--candidate C`` (a 5-D candidate, e.g. a round of ``abfcert train barrier --system
  dynamic5``): its boundary cells from the classification, the share of each face of the
  domain where float B ≥ 0 (the enclosure rule B < 0 on ∂D), the share of points of its zero
  level where float L_f B > 0 at both extreme κ (is the barrier right, whatever the bounds
  say), and a seeded sample of its boundary cells refined with the default leaf budget:
  the share certified, the seconds per cell, and the full refinement extrapolated from them
  — with the settings of the shipped check command (``CHECK``: cyclic split, κ split, the
  affine Lie bound, side budget 65,536; certificates/dynamic-5d/README.md), and with
  ``--compare-splits`` also with the default interval bound under each refinement split
  (``all``: 2^d children a level; ``cyclic``: two, the dimensions in turn); the leaves of the
  cells each certifies counted apart, and the sample's ε (its uncertified cells against
  those plus its certified cells with a proven zero, as the certificate counts). Also the
  rules that reject a candidate whatever its ε, proved as the check proves them (``CHECK``'s
  side budget): enclosure on every cell touching ∂D (cells unproved, and
  those where B ≥ 0 is proved at a point, by face) and separation on the unsafe and initial
  boxes; and the shape of {B ≥ 0}: its cells proved inside, and its principal standard
  deviations in base-cell units (a set thinner than a few cells along some axis has almost
  no inside cells, and every cell across it is a boundary cell). A candidate's entry is
  stored under its ``--label``.

Prints tables and writes ``benchmarks/results/dynamic5.json``. Run with the machine's load
(``uptime``) recorded beside it: every time here is wall time.
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import multiprocessing  # noqa: E402
import resource  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "dynamic5.json"

SCALING = {
    ("stable", 3): (40, 60, 80),
    ("stable", 4): (12, 18, 24),
    ("stable", 5): (10, 14, 18),
    ("drifting", 3): (20, 30, 40),
    ("drifting", 4): (8, 10, 12),
    ("drifting", 5): (6, 8, 10),
}
"""Cells per edge of the base grids, per (variant, dimension)."""
DRIFT_DEPTH = 2  # refinement levels of the drifting ball (a 5-D split has 32 children)
CHECK = {
    "split": "cyclic",
    "split_disturbances": True,
    "lie_bound": "affine",
    "side_leaves_per_cell": 65_536,
}
"""The settings of the shipped 5-D check command (certificates/dynamic-5d/README.md)."""


def _cases() -> Any:
    sys.path[:0] = [str(ROOT / "tests"), str(ROOT / "tests" / "check")]
    import cases

    return cases


def _one(args: tuple[str, int, int]) -> dict[str, Any]:
    """One check in this (fresh) process."""
    variant, n, cells = args
    from abfcert.check.run import check_candidate
    from abfcert.check.settings import Settings

    cases = _cases()
    k = 2.0 if variant == "drifting" else None
    data = json.dumps(cases.ball(n, cells, k)).encode()
    depth = DRIFT_DEPTH if variant == "drifting" else 30
    t = time.perf_counter()
    r = check_candidate(data, Settings(workers=1, depth=depth))
    seconds = time.perf_counter() - t
    p = r.predicate
    return {
        "variant": variant,
        "n": n,
        "cells_per_edge": cells,
        "base_cells": cells**n,
        "boundary_cells": int(r.cells.b_index.size),
        "leaves_examined": int(r.cells.leaves.sum()),
        "uncertified": p.counts.uncertified,
        "epsilon_cells": p.epsilon.cells,
        "epsilon_area": p.epsilon.area_estimate,
        "cap_share": cases.cap_share(n, 0.5) if k else 0.0,
        "check_seconds": round(seconds, 3),
        "stages": dict(p.timings.stages),
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
    }


def _fresh(args: tuple[str, int, int]) -> dict[str, Any]:
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(1, maxtasksperchild=1) as pool:
        return pool.apply(_one, (args,))  # type: ignore[no-any-return]


def _line(x: list[float], y: list[float]) -> dict[str, float]:
    """Least squares y ≈ a·x + b, with R²."""
    xa, ya = np.array(x, float), np.array(y, float)
    a, b = np.polyfit(xa, ya, 1)
    res = ya - (a * xa + b)
    tot = ((ya - ya.mean()) ** 2).sum()
    return {
        "per_boundary_cell": float(a),
        "intercept": float(b),
        "r2": float(1 - (res**2).sum() / tot) if tot > 0 else 1.0,
    }


def scaling() -> dict[str, Any]:
    rows = []
    for (variant, n), sizes in SCALING.items():
        for cells in sizes:
            r = _fresh((variant, n, cells))
            rows.append(r)
            print(
                f"{variant:8s} n={n} {cells:3d}^{n} = {r['base_cells']:>10,} cells: "
                f"{r['boundary_cells']:>8,} boundary, {r['leaves_examined']:>9,} leaves, "
                f"{r['check_seconds']:8.2f} s, {r['peak_rss_mb']:7.1f} MB, "
                f"ε_cells {r['epsilon_cells']}, ε_area {r['epsilon_area']} (cap {r['cap_share']:.4f})",
                flush=True,
            )
    fits = {}
    for variant, n in SCALING:
        sel = [r for r in rows if r["variant"] == variant and r["n"] == n]
        fits[f"{variant}_{n}d"] = {
            "seconds_vs_boundary": _line(
                [r["boundary_cells"] for r in sel], [r["check_seconds"] for r in sel]
            ),
            "rss_mb_vs_boundary": _line(
                [r["boundary_cells"] for r in sel], [r["peak_rss_mb"] for r in sel]
            ),
            "seconds_vs_base_cells": _line(
                [r["base_cells"] for r in sel], [r["check_seconds"] for r in sel]
            ),
        }
    for key, f in fits.items():
        s = f["seconds_vs_boundary"]
        print(f"{key}: {1e3 * s['per_boundary_cell']:.3f} ms per boundary cell, R² {s['r2']:.3f}")
    return {"rows": rows, "fits": fits}


def _zero_level(p: Any, rng: np.random.Generator, n: int = 20_000) -> np.ndarray:
    """Points of {B = 0}: bisection along random segments whose ends B separates."""
    a = rng.uniform(p.domain_lo, p.domain_hi, (n, p.n_dims))
    b = rng.uniform(p.domain_lo, p.domain_hi, (n, p.n_dims))
    fa, fb = p.barrier.points(a), p.barrier.points(b)
    keep = np.sign(fa) * np.sign(fb) < 0
    a, b, fa = a[keep], b[keep], fa[keep]
    for _ in range(50):
        m = 0.5 * (a + b)
        fm = p.barrier.points(m)
        same = np.sign(fm) == np.sign(fa)
        a = np.where(same[:, None], m, a)
        fa = np.where(same, fm, fa)
        b = np.where(same[:, None], b, m)
    return 0.5 * (a + b)  # type: ignore[no-any-return]


def _shape(p: Any, grid: Any, rng: np.random.Generator, n: int = 400_000) -> dict[str, Any]:
    """Principal standard deviations of uniform points of {B ≥ 0}, in base-cell units."""
    x = rng.uniform(p.domain_lo, p.domain_hi, (n, p.n_dims))
    z = x[p.barrier.points(x) >= 0] / (np.asarray(p.domain_hi) - p.domain_lo) * grid.shape
    if z.shape[0] < 2 * p.n_dims:
        return {"points": int(z.shape[0])}
    w, v = np.linalg.eigh(np.cov(z.T))
    return {
        "points": int(z.shape[0]),
        "principal_std_cells": [round(float(a), 3) for a in np.sqrt(np.maximum(w, 0.0))],
        "thinnest_axis": [round(float(a), 3) for a in v[:, 0]],
    }


def _side_conditions(p: Any, cand: Any, grid: Any, s: Any, status: np.ndarray) -> dict[str, Any]:
    """Enclosure and separation, proved as the check proves them (same settings)."""
    from abfcert.check.enclosure import enclosure_failures
    from abfcert.check.separation import check_box

    t = time.perf_counter()
    touching = np.nonzero(grid.touches_boundary(np.arange(grid.n_cells, dtype=np.int64)))[0]
    failed, refuted = [], []
    for k in range(0, touching.size, 20_000):
        chunk = touching[k : k + 20_000]
        f, _, r, _ = enclosure_failures(p, grid, s, chunk, status[chunk])
        failed.append(f)
        refuted.append(r)
    bad, wrong = np.concatenate(failed), np.concatenate(refuted)
    idx = grid.multi_index(wrong)
    faces = {}  # a cell on an edge of D counts on each face it touches
    for i, dim in enumerate(p.dims):
        faces[f"{dim}_lo"] = int((idx[i] == 0).sum())
        faces[f"{dim}_hi"] = int((idx[i] == grid.shape[i] - 1).sum())
    boxes = []
    for kind, group in (("unsafe", cand.unsafe), ("initial", cand.initial)):
        for i, box in enumerate(group):
            r = check_box(p, grid, s, box, i, unsafe=kind == "unsafe", status=status)
            boxes.append(
                {"kind": kind, "index": i, "cells": r.cells, "proved": r.proved}
                | {"failed_cells": r.failed_cells, "proven_failures": r.proven}
            )
    return {
        "enclosure_cells": int(touching.size),
        "enclosure_unproved": int(bad.size),
        "enclosure_proven_failures": int(wrong.size),
        "enclosure_proven_failures_by_face": faces,
        "separation": boxes,
        "seconds": round(time.perf_counter() - t, 2),
    }


def _epsilon(certified: np.ndarray, zero: np.ndarray) -> float | None:
    """The certificate's ε over a sample: uncertified / (uncertified + certified with a zero)."""
    bad = int((~certified).sum())
    den = bad + int((certified & zero).sum())
    return bad / den if den else None


def _refined(p: Any, grid: Any, s: Any, pick: np.ndarray, zero: np.ndarray) -> dict[str, Any]:
    """Refine the sampled cells with settings ``s``: counts, leaves, ε and seconds."""
    from abfcert.check.cells import CERTIFIED, UNDECIDED, VIOLATION, refine_cells

    t = time.perf_counter()
    r = refine_cells(p, grid, s, pick, s.max_leaves_per_cell)
    ok = r.status == CERTIFIED
    return {
        "certified": int(ok.sum()),
        "violation": int((r.status == VIOLATION).sum()),
        "undecided": int((r.status == UNDECIDED).sum()),
        "leaves": int(r.leaves.sum()),
        "leaves_per_certified_cell_mean": float(r.leaves[ok].mean()) if ok.any() else None,
        "leaves_per_certified_cell_p90": float(np.percentile(r.leaves[ok], 90))
        if ok.any()
        else None,
        "max_depth": int(r.depth.max()) if r.depth.size else 0,
        "epsilon": _epsilon(ok, zero),
        "seconds": round(time.perf_counter() - t, 2),
    }


def candidate(
    path: Path, sample: int, seed: int = 0, label: str = "", compare_splits: bool = False
) -> dict[str, Any]:
    from dataclasses import replace

    from abfcert.check.classify import classify
    from abfcert.check.grid import Grid
    from abfcert.check.problem import compile_candidate
    from abfcert.check.settings import Settings
    from abfcert.check.status import BOUNDARY, INSIDE
    from abfcert.check.witness import lie_points
    from abfcert.check.zeros import proven_zeros
    from abfcert.schema import load_candidate

    data = path.read_bytes()
    cand = load_candidate(data)
    p = compile_candidate(cand)
    grid = Grid.build(cand.domain.lo, cand.domain.hi, cand.grid.cells)
    s = Settings(workers=1)
    rng = np.random.default_rng(seed)
    x = _zero_level(p, rng)
    worst = np.full(x.shape[0], np.inf)
    k = p.disturbance_columns[0]
    for kap in (p.var_lo[k], p.var_hi[k]):
        fixed = np.zeros((x.shape[0], p.var_lo.size))
        fixed[:, k] = kap
        worst = np.minimum(worst, lie_points(p, x, fixed))
    inside = p.barrier.points(rng.uniform(p.domain_lo, p.domain_hi, (20_000, p.n_dims))) >= 0
    faces = {}
    for i, dim in enumerate(p.dims):  # enclosure: B < 0 on ∂D; where does {B ≥ 0} reach it
        for side, v in (("lo", p.domain_lo[i]), ("hi", p.domain_hi[i])):
            y = rng.uniform(p.domain_lo, p.domain_hi, (4000, p.n_dims))
            y[:, i] = v
            faces[f"{dim}_{side}"] = float((p.barrier.points(y) >= 0).mean())
    t = time.perf_counter()
    status, _, _ = classify(p, grid, s, np.arange(grid.n_cells, dtype=np.int64))
    t_classify = time.perf_counter() - t
    boundary = np.nonzero(status == BOUNDARY)[0]
    pick = np.sort(rng.choice(boundary, size=min(sample, boundary.size), replace=False))
    zero, _ = proven_zeros(p, *grid.boxes(pick))
    r = _refined(p, grid, replace(s, **CHECK), pick, zero)
    print(f"shipped check's settings: {r}")
    splits = {}
    for split in ("all", "cyclic") if compare_splits else ():
        splits[split] = _refined(p, grid, replace(s, split=split), pick, zero)
        print(f"split {split} (interval bound): {splits[split]}")
    per_cell = r["seconds"] / max(1, pick.size)
    out = {
        "candidate": label or str(path),
        "settings": CHECK,
        "grid": list(cand.grid.cells),
        "base_cells": grid.n_cells,
        "boundary_cells": int(boundary.size),
        "inside_cells": int((status == INSIDE).sum()),
        "classify_seconds": round(t_classify, 2),
        "shape": _shape(p, grid, rng),
        "side_conditions": _side_conditions(p, cand, grid, replace(s, **CHECK), status),
        "inside_volume_share": float(inside.mean()),
        "face_share_b_nonnegative": faces,
        "zero_points": int(x.shape[0]),
        "zero_points_float_lie_positive_share": float((worst > 0).mean()),
        "sample": int(pick.size),
        "sample_leaf_budget": s.max_leaves_per_cell,
        "sample_certified": r["certified"],
        "sample_violation": r["violation"],
        "sample_undecided": r["undecided"],
        "sample_leaves": r["leaves"],
        "sample_max_depth": r["max_depth"],
        "sample_epsilon": r["epsilon"],
        "sample_seconds": r["seconds"],
        "seconds_per_boundary_cell": round(per_cell, 3),
        "extrapolated_refinement_seconds": round(per_cell * boundary.size, 0),
        "splits": splits,
    }
    for key, v in out.items():
        print(f"{key}: {v}")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--candidate", type=Path, default=None, help="a 5-D candidate to analyse")
    ap.add_argument("--sample", type=int, default=40, help="boundary cells refined from it")
    ap.add_argument("--label", default="", help="how the candidate was made (recorded)")
    ap.add_argument("--no-scaling", action="store_true", help="skip the ball scaling runs")
    ap.add_argument(
        "--compare-splits", action="store_true", help="also refine under each split, interval bound"
    )
    args = ap.parse_args()
    old = json.loads(OUT.read_text()) if OUT.exists() else {}
    result: dict[str, Any] = dict(old)
    result["load_average_at_start"] = list(os.getloadavg())
    if not args.no_scaling:
        result["scaling"] = scaling()
    if args.candidate is not None:
        entry = candidate(
            args.candidate, args.sample, label=args.label, compare_splits=args.compare_splits
        )
        result.setdefault("candidates", {})[entry["candidate"]] = entry
    result["load_average_at_end"] = list(os.getloadavg())
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {OUT.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
