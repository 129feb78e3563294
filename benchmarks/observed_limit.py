"""The dynamic row's interval target against what the problem allows: for each hidden box H,
the most of a (row-convex) barrier's boundary that *any* sound check could certify over
(d_e, θ_e), whatever the barrier and the policy (:mod:`abfcert.learn.observed_limit`).

For each box: the band of θ_e where no zero can pass, the rows where exits / entries cannot,
the upper bound on the certified share by the θ_e-span of {B ≥ 0} (and its best over every
span containing the initial set's), the shipped candidate's own zero set against the cone
(float64 scan: an estimate), and the checker's interval share of that candidate with H swapped
in (depth 0). The consistency column counts checker-certified cells that hold a zero the lemma
forbids — it must be 0, or the checker or the lemma is wrong. The shipped interval certificate
(depth 2) is checked the same way.

Prints a table and writes ``benchmarks/results/observed_limit.json``.
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "observed_limit.json"
DYN = ROOT / "certificates" / "dynamic"
SPANS = (0.3, 0.5, 0.7, 0.99)


def _boxes(cand: dict[str, Any], instance: Any) -> list[tuple[str, np.ndarray, np.ndarray]]:
    cols = list(instance.hidden_columns)
    full = np.array(cand["samples"]["full_states"]["points"])[:, cols]
    mid = np.median(full, axis=0)
    lo0, hi0 = np.array(cand["hidden"]["lo"]), np.array(cand["hidden"]["hi"])
    init = (np.array(instance.initial_lo)[cols], np.array(instance.initial_hi)[cols])
    out = [("the initial hidden box", *init)]
    for s in (0.25, 0.5, 1.0):
        out.append((f"H × {s:g}", mid + s * (lo0 - mid), mid + s * (hi0 - mid)))
    return out


def _forbidden_certified(status: np.ndarray, scan: Any) -> int:
    """Checker-certified cells holding a zero the lemma says no check can certify."""
    from abfcert.check.status import CERTIFIED

    grid = status.reshape(150, 150)
    cells = np.concatenate([scan.exit_cells, scan.entry_cells])
    return int(sum(grid[i, j] == CERTIFIED for i, j in cells))


def _span(status: np.ndarray, rows: list[Any]) -> tuple[float, float]:
    from abfcert.check.status import INSIDE

    grid = status.reshape(150, 150)
    js = np.nonzero((grid >= INSIDE).any(axis=0))[0]
    return rows[int(js.min())].lo, rows[int(js.max())].hi


def _span_needed(rows: list[Any], target: float) -> float | None:
    """The least s with the bound for |θ_e| ≤ s reaching the target (None: no span does)."""
    from abfcert.learn import observed_limit as ol

    for r in rows:
        if r.hi > 0 and ol.share_bound(rows, (-r.hi, r.hi)) >= target:
            return r.hi
    return None


D_EDGES, T_EDGES = np.linspace(-3, 3, 151), np.linspace(-1, 1, 151)


def _limits(lo: np.ndarray, hi: np.ndarray, data: bytes) -> tuple[list[Any], Any]:
    """The rows' limits under H = [lo, hi] and the candidate's zero scan against them."""
    from abfcert.check.problem import compile_candidate
    from abfcert.learn import observed_limit as ol
    from abfcert.learn.instance import DYNAMIC
    from abfcert.schema import load_candidate

    flow = ol.ObservedFlow.of(DYNAMIC.model(), (0, 1), lo, hi, [-0.02], [0.02])
    rows = ol.row_limits(flow, (D_EDGES, T_EDGES))
    p = compile_candidate(load_candidate(data))
    scan = ol.scan_zeros(p.barrier.points, p.barrier.gradient_points, flow, D_EDGES, rows)
    return rows, scan


def analyse(name: str, lo: np.ndarray, hi: np.ndarray, cand: dict[str, Any]) -> dict[str, Any]:
    import abfcert
    from abfcert.api import build_settings
    from abfcert.check.decisions import decode_decisions
    from abfcert.learn import observed_limit as ol
    from abfcert.learn.hiddensearch import with_box

    t0 = time.perf_counter()
    data = with_box(cand, lo, hi)
    rows, scan = _limits(lo, hi, data)
    band = [r for r in rows if not r.exits and not r.entries]
    best, best_span = ol.best_share_bound(rows, (-0.2, 0.2))
    t1 = time.perf_counter()
    pred = abfcert.check(
        data, settings=build_settings(depth=0, near_boundary_only=True, workers=1)
    ).predicate
    status = decode_decisions(pred.decisions, 22_500)
    span = _span(status, rows)
    return {
        "box": name,
        "lo": [float(v) for v in lo],
        "hi": [float(v) for v in hi],
        "band": [band[0].lo, band[-1].hi] if band else None,
        "band_rows": len(band),
        "bound_by_span": {f"|θ_e| ≤ {s:g}": ol.share_bound(rows, (-s, s)) for s in SPANS},
        "best_bound": best,
        "span_needed_for_target": _span_needed(rows, 0.864),
        "best_span": list(best_span),
        "candidate_span": list(span),
        "bound_at_candidate_span": ol.share_bound(rows, span),
        "candidate_zero_cells": int(scan.cells.shape[0]),
        "candidate_admissible_share": scan.admissible_share,
        "checker_certified_with_zero": pred.counts.certified_with_zero,
        "checker_proven_zero": pred.counts.proven_zero,
        "checker_share_depth0": pred.counts.certified_with_zero / max(pred.counts.proven_zero, 1),
        "forbidden_cells_tested": int(scan.exit_cells.shape[0] + scan.entry_cells.shape[0]),
        "forbidden_cells_certified": _forbidden_certified(status, scan),
        "analysis_seconds": round(t1 - t0, 1),
        "check_seconds": round(time.perf_counter() - t1, 1),
    }


def shipped_consistency(cand: dict[str, Any]) -> dict[str, Any]:
    """The shipped interval certificate (depth 2) against the lemma for its own H."""
    import base64

    from abfcert.check.decisions import decode_decisions
    from abfcert.schema import certificate as cm

    env = json.loads((DYN / "interval.cert.json").read_text())
    pred = json.loads(base64.b64decode(env["payload"]))["predicate"]
    status = decode_decisions(cm.Decisions.model_validate(pred["decisions"]), 22_500)
    lo, hi = np.array(cand["hidden"]["lo"]), np.array(cand["hidden"]["hi"])
    _, scan = _limits(lo, hi, (DYN / "candidate.json").read_bytes())
    return {
        "certificate": "certificates/dynamic/interval.cert.json",
        "depth": pred["settings"]["depth"],
        "forbidden_cells_tested": int(scan.exit_cells.shape[0] + scan.entry_cells.shape[0]),
        "forbidden_cells_certified": _forbidden_certified(status, scan),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    from abfcert.learn.instance import DYNAMIC

    cand = json.loads((DYN / "candidate.json").read_text())
    t = time.perf_counter()
    res = [analyse(n, lo, hi, cand) for n, lo, hi in _boxes(cand, DYNAMIC)]
    out = {
        "candidate": "certificates/dynamic/candidate.json",
        "grid": [150, 150],
        "kappa": [-0.02, 0.02],
        "target_interval_percent": 86.4,
        "boxes": res,
        "shipped_interval_certificate": shipped_consistency(cand),
        "load_average_1min_start": os.getloadavg()[0],
        "seconds": round(time.perf_counter() - t, 1),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2, ensure_ascii=False) + "\n")
    _print(out)


def _print(out: dict[str, Any]) -> None:
    head = ["H", "no-zero band θ_e", *[f"≤{s:g}" for s in SPANS], "best", "cand span"]
    head += ["|θ_e| span for 86.4", "cand cone", "checker d0", "forbidden cert."]
    print(" | ".join(head))
    for r in out["boxes"]:
        band = "—" if r["band"] is None else f"[{r['band'][0]:.3f}, {r['band'][1]:.3f}]"
        cells = [r["box"], band, *[f"{100 * v:.1f}" for v in r["bound_by_span"].values()]]
        cells += [f"{100 * r['best_bound']:.1f}", f"{100 * r['bound_at_candidate_span']:.1f}"]
        need = r["span_needed_for_target"]
        cells += ["none" if need is None else f"{need:.2f}"]
        cells += [f"{100 * r['candidate_admissible_share']:.1f}"]
        cells += [f"{100 * r['checker_share_depth0']:.1f}"]
        cells += [f"{r['forbidden_cells_certified']}/{r['forbidden_cells_tested']}"]
        print(" | ".join(cells))
    s = out["shipped_interval_certificate"]
    print(
        f"shipped interval certificate (depth {s['depth']}): "
        f"{s['forbidden_cells_certified']}/{s['forbidden_cells_tested']} forbidden cells certified"
    )
    print(f"{out['seconds']} s")


if __name__ == "__main__":
    main()
