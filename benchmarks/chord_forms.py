"""Chord-slope forms in the affine Lie bound (:mod:`abfcert.interval.chord`), on the shipped 5-D
candidate: what they gain over the mean-value forms alone.

* ``widths``: leaves centred on 300 points of {B = 0}, of 1/4 and 1/8 of a base cell, over κ's
  whole interval and its upper half: the median width of the affine Lie bound and the share of
  leaves whose lower bound is positive, with the chord forms off (mean-value forms only), on
  for the policy's tanh squash and the dynamics' atan/tanh only, and on everywhere (also the
  barrier's σ′ in ∇B); the seconds of each bound, and the sampled range of L_f B (256 points
  a leaf) as the floor.
* ``refined``: the seeded 600-cell sample of ``disturbance_split.py`` refined under
  ``--split cyclic --split-disturbances --lie-bound affine``, chord forms off and on at the
  default per-cell budget, and on at the larger budgets of ``--budgets``: ε over the sample as
  the certificate counts it, certified cells, proven violations, leaves, seconds.

"Off" is the checker with ``affine_form.apply`` ignoring the shape it is given (a benchmark
switch only; the checker always uses the forms). Prints tables and writes
``benchmarks/results/chord_forms.json``. One worker; wall times.
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Iterator  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
OUT = ROOT / "benchmarks" / "results" / "chord_forms.json"
CANDIDATE = ROOT / "certificates" / "dynamic-5d" / "candidate.json"
LEAF_FRACTIONS = (0.25, 0.125)
MODES = ("off", "squash and dynamics", "all")


@contextlib.contextmanager
def chord_forms(mode: str) -> Iterator[None]:
    """``off``: no shape reaches the forms; ``squash and dynamics``: all but ∇B's σ′."""
    from abfcert.interval import affine_form as af
    from abfcert.interval import chord

    real = af.apply

    def apply(x: Any, value: Any, d1: Any, shape: Any = None) -> Any:
        keep = mode == "all" or (mode != "off" and shape is not chord.TANH_D1)
        return real(x, value, d1, shape if keep else None)

    af.apply = apply  # type: ignore[assignment]
    try:
        yield
    finally:
        af.apply = real  # type: ignore[assignment]


def widths(p: Any, grid: Any, zero_points: np.ndarray) -> list[dict[str, Any]]:
    from disturbance_split import zero_leaves

    from abfcert.check.lie_form import lie_bounds
    from abfcert.check.witness import lie_points

    k = p.disturbance_columns[0]
    w_lo, w_hi = float(p.var_lo[k]), float(p.var_hi[k])
    x = zero_points[:300]
    rows = []
    for frac in LEAF_FRACTIONS:
        lo, hi = zero_leaves(p, grid, x, frac)
        for label, a, b in (("W", w_lo, w_hi), ("half of W", 0.5 * (w_lo + w_hi), w_hi)):
            lo[:, k], hi[:, k] = a, b
            rng = np.random.default_rng(1)
            pts = (
                lo[:, None, :]
                + rng.uniform(size=(x.shape[0], 256, lo.shape[1])) * (hi - lo)[:, None, :]
            )
            flat = pts.reshape(-1, lo.shape[1])
            true = lie_points(p, flat[:, list(p.dim_columns)], flat).reshape(x.shape[0], -1)
            row: dict[str, Any] = {
                "leaf_edge_cells": frac,
                "w": label,
                "sampled_width_median": round(float(np.median(true.max(1) - true.min(1))), 3),
            }
            for mode in MODES:
                with chord_forms(mode):
                    t = time.perf_counter()
                    f_lo, f_hi = lie_bounds(p, lo, hi)
                    dt = time.perf_counter() - t
                assert (f_lo <= true.min(1)).all() and (f_hi >= true.max(1)).all()
                row[mode] = {
                    "width_median": round(float(np.median(f_hi - f_lo)), 3),
                    "lower_positive_share": round(float((f_lo > 0).mean()), 3),
                    "seconds": round(dt, 3),
                }
            rows.append(row)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--candidate", type=Path, default=CANDIDATE)
    ap.add_argument("--sample", type=int, default=600)
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--budgets", default="8192,16384", help="larger per-cell budgets, chord on")
    a = ap.parse_args()

    from disturbance_split import _refined, boundary_sample

    from abfcert.check.settings import Settings

    s0 = Settings(workers=1)
    p, grid, x, pick, zero = boundary_sample(a.candidate, a.sample, s0)

    out: dict[str, Any] = {
        "candidate": str(
            a.candidate.relative_to(ROOT) if a.candidate.is_absolute() else a.candidate
        ),
        "sample": int(pick.size),
        "leaf_budget": s0.max_leaves_per_cell,
        "load_before": os.getloadavg()[0],
        "widths": widths(p, grid, x),
    }
    print(f"{'leaf':>6}  {'W':<11}{'sampled':>8}" + "".join(f"{m:>26}" for m in MODES))
    for r in out["widths"]:
        cells = "".join(
            f"{r[m]['width_median']:>10} {r[m]['lower_positive_share']:>6} {r[m]['seconds']:>7}s"
            for m in MODES
        )
        print(f"{r['leaf_edge_cells']:>6}  {r['w']:<11}{r['sampled_width_median']:>8}{cells}")
    refined = []
    print(
        f"\n{'chord forms':<12}{'budget':>8}{'ε':>8}{'certified':>11}{'violations':>11}"
        f"{'leaves':>11}{'seconds':>9}"
    )
    runs = [("off", s0.max_leaves_per_cell), ("all", s0.max_leaves_per_cell)]
    runs += [("all", int(b)) for b in a.budgets.split(",") if b]
    for mode, budget in runs:
        s = replace(
            s0,
            split="cyclic",
            lie_bound="affine",
            split_disturbances=True,
            max_leaves_per_cell=budget,
        )
        with chord_forms(mode):
            r = {"chord_forms": mode, "leaf_budget": budget, **_refined(p, grid, s, pick, zero)}
        refined.append(r)
        print(
            f"{mode:<12}{budget:>8}{100 * r['epsilon']:>7.1f}%{r['certified']:>11}"
            f"{r['violation']:>11}{r['leaves']:>11,}{r['seconds']:>9}"
        )
    out["refined"] = refined
    out["load_after"] = os.getloadavg()[0]
    a.out.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
