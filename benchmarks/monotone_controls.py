"""The affine Lie bound's monotone substitution (``check --monotone-controls``) on the shipped
5-D candidate: what taking the lower bound at CROWN's linear bounds of the controls gains.

* ``widths``: leaves centred on 300 points of {B = 0}, of 1/4, 1/8 and 1/16 of a base cell,
  over κ's whole interval and its upper half: the share of leaves whose lower bound is
  positive without and with the substitution, the median gain of the lower bound, the share
  of leaves where each control's sign is proved over the whole control box (the bound itself
  tests it over the far narrower hull of the leaf's control values), the seconds of each
  bound; and the sampled
  minimum of L_f B (256 points a leaf), which both lower bounds must stay below.
* ``refined``: the seeded 600-cell sample of ``disturbance_split.py`` refined under
  ``--split cyclic --split-disturbances --lie-bound affine`` at the default per-cell budget,
  without and with ``--monotone-controls``: ε over the sample as the certificate counts it,
  certified cells, proven violations, leaves, seconds.

Prints tables and writes ``benchmarks/results/monotone_controls.json``. One worker; wall and
CPU times.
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
OUT = ROOT / "benchmarks" / "results" / "monotone_controls.json"
CANDIDATE = ROOT / "certificates" / "dynamic-5d" / "candidate.json"
LEAF_FRACTIONS = (0.25, 0.125, 0.0625)


def _signs(p: Any, lo: np.ndarray, hi: np.ndarray, g: tuple[Any, Any]) -> list[float]:
    """Share of leaves where each control's sign is proved, over the whole control box."""
    from abfcert.check.lie_form import monotone_in_controls

    n = lo.shape[0]
    c_lo, c_hi = np.tile(p.control_lo, (n, 1)), np.tile(p.control_hi, (n, 1))
    rising, falling = monotone_in_controls(p, lo, hi, g, c_lo, c_hi)
    return [round(float(s), 3) for s in (rising | falling).mean(axis=0)]


def widths(p: Any, grid: Any, zero_points: np.ndarray) -> list[dict[str, Any]]:
    from disturbance_split import zero_leaves

    from abfcert.check.lie_form import lie_bounds
    from abfcert.check.witness import lie_points

    k = p.disturbance_columns[0]
    w_lo, w_hi = float(p.var_lo[k]), float(p.var_hi[k])
    x = zero_points[:300]
    dc = list(p.dim_columns)
    rows = []
    for frac in LEAF_FRACTIONS:
        lo, hi = zero_leaves(p, grid, x, frac)
        _, _, g_lo, g_hi = p.barrier.value_and_gradient_bounds(lo[:, dc], hi[:, dc])
        for label, a, b in (("W", w_lo, w_hi), ("half of W", 0.5 * (w_lo + w_hi), w_hi)):
            lo[:, k], hi[:, k] = a, b
            rng = np.random.default_rng(1)
            pts = (
                lo[:, None, :]
                + rng.uniform(size=(x.shape[0], 256, lo.shape[1])) * (hi - lo)[:, None, :]
            )
            flat = pts.reshape(-1, lo.shape[1])
            floor = lie_points(p, flat[:, dc], flat).reshape(x.shape[0], -1).min(axis=1)
            t = time.perf_counter()
            a_lo, _ = lie_bounds(p, lo, hi)
            t_plain = time.perf_counter() - t
            t = time.perf_counter()
            m_lo, _ = lie_bounds(p, lo, hi, grad=(g_lo, g_hi))
            t_mono = time.perf_counter() - t
            assert (a_lo <= floor).all() and (m_lo <= floor).all()
            rows.append(
                {
                    "leaf_edge_cells": frac,
                    "w": label,
                    "lower_positive_share": round(float((a_lo > 0).mean()), 3),
                    "lower_positive_share_monotone": round(float((m_lo > 0).mean()), 3),
                    "lower_gain_median": round(float(np.median(m_lo - a_lo)), 3),
                    "sign_proved_share": _signs(p, lo, hi, (g_lo, g_hi)),
                    "seconds": round(t_plain, 3),
                    "seconds_monotone": round(t_mono, 3),
                }
            )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--candidate", type=Path, default=CANDIDATE)
    ap.add_argument("--sample", type=int, default=600)
    ap.add_argument("--out", type=Path, default=OUT)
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
    print(f"{'leaf':>7}  {'W':<10}{'>0 plain':>9}{'>0 mono':>9}{'gain':>7}  signs (controls)")
    for r in out["widths"]:
        print(
            f"{r['leaf_edge_cells']:>7}  {r['w']:<10}{r['lower_positive_share']:>9}"
            f"{r['lower_positive_share_monotone']:>9}{r['lower_gain_median']:>7}  "
            f"{r['sign_proved_share']}"
        )
    refined = []
    print(f"\n{'monotone':<10}{'ε':>8}{'certified':>11}{'violations':>11}{'leaves':>11}{'s':>8}")
    for mono in (False, True):
        s = replace(
            s0,
            split="cyclic",
            lie_bound="affine",
            split_disturbances=True,
            monotone_controls=mono,
        )
        cpu = time.process_time()
        r = {"monotone_controls": mono, **_refined(p, grid, s, pick, zero)}
        r["cpu_seconds"] = round(time.process_time() - cpu, 1)
        refined.append(r)
        print(
            f"{'yes' if mono else 'no':<10}{100 * r['epsilon']:>7.1f}%{r['certified']:>11}"
            f"{r['violation']:>11}{r['leaves']:>11,}{r['seconds']:>8}"
        )
    out["refined"] = refined
    out["load_after"] = os.getloadavg()[0]
    a.out.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
