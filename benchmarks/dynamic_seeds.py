"""The dynamic row's SAC seed against its barrier's estimate: how the policy seed moves the
sampled-mode certified share (issue 11).

For each SAC seed: ``abfcert train policy --system dynamic --seed N`` (the preset, unchanged),
then, for each barrier seed B, the barrier pipeline on that policy as ``abfcert train barrier
--system dynamic --seed B`` runs it, but without the final checks (``--no-final-check``, one
worker): the adversarial rounds' own sampled-mode check gives each round's worst-class ε, and
the pipeline keeps its best round. The policy's own metrics (the trainer's evaluation on its
fixed starts) are recorded beside it. The SAC seeds run two at a time, each in its own
single-threaded process. ``--barrier-seeds 0 1 2`` shows how much of a row's share is the
policy and how much the barrier's own training.

The shipped policy's seed was picked from this table by the estimate: that is model selection
on the quantity reported, and the READMEs say so. The spread across seeds is the point.

Prints a table and writes ``benchmarks/results/dynamic_seeds.json``.
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "dynamic_seeds.json"


def one_seed(seed: int, run_root: Path, barrier_seeds: tuple[int, ...]) -> list[dict[str, Any]]:
    """Train the seed's policy, run the barrier pipeline on it once per barrier seed, and
    summarise each run with the policy's metrics."""
    from abfcert.learn import presets
    from abfcert.learn.adversarial import run_barrier
    from abfcert.learn.policy import train_policy
    from abfcert.learn.runfolder import RunFolder

    t0 = time.perf_counter()
    pol = presets.full(seed, 1, "dynamic")
    block, log = train_policy(pol.policy, pol.instance, show_progress=False)
    policy_seconds = round(time.perf_counter() - t0, 1)
    rows = []
    for b in barrier_seeds:
        t1 = time.perf_counter()
        pre = presets.full(b, 1, "dynamic")
        res = run_barrier(
            pre.barrier,
            block,
            RunFolder(run_root / f"seed-{seed}" / f"barrier-{b}"),
            instance=pre.instance,
            final_check=False,
            show_progress=False,
            name="dynamic-sac-barrier",
        )
        rows.append(_row(seed, b, log, res, policy_seconds, time.perf_counter() - t1))
    return rows


def _row(
    seed: int, barrier_seed: int, log: dict[str, Any], res: Any, policy_s: float, barrier_s: float
) -> dict[str, Any]:
    worst = [r["verdict_value"] for r in res.rounds]
    best = next(r for r in res.rounds if r["round"] == res.best_round)
    m = log["best_metrics"]
    return {
        "policy_seed": seed,
        "barrier_seed": barrier_seed,
        "policy_best_step": log["best_step"],
        "policy_mean_abs_d_e": m["mean_abs_d_e"],
        "policy_mean_abs_theta_e": m["mean_abs_theta_e"],
        "policy_failed_share": m["failed_share"],
        "best_round": res.best_round,
        "rounds": len(res.rounds),
        "certified_percent_worst_class": 100 * (1 - best["verdict_value"]),
        "certified_percent_overall": 100 * (1 - best["epsilon"]),
        "uncertified": best["uncertified"],
        "boundary": best["boundary"],
        "rounds_percent_range": [100 * (1 - max(worst)), 100 * (1 - min(worst))],
        "policy_seconds": policy_s,
        "barrier_seconds": round(barrier_s, 1),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6])
    ap.add_argument("--barrier-seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--run-dir", type=Path, default=ROOT / "runs" / "dynamic-seeds")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    t = time.perf_counter()
    load = os.getloadavg()[0]
    n = len(args.seeds)
    bs = tuple(args.barrier_seeds)
    with ProcessPoolExecutor(args.processes) as ex:
        per = list(ex.map(one_seed, args.seeds, [args.run_dir] * n, [bs] * n))
    out = {
        "system": "dynamic",
        "barrier_seeds": list(bs),
        "check": "sampled mode, the adversarial rounds' own (no final check)",
        "target_sampled_percent": 97.0,
        "paper_sampled_percent": 86.4,
        "seeds": [r for rows in per for r in rows],
        "processes": args.processes,
        "load_average_1min_start": load,
        "seconds": round(time.perf_counter() - t, 1),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2, ensure_ascii=False) + "\n")
    _print(out)


def _print(out: dict[str, Any]) -> None:
    head = ["seed", "barrier", "best step", "|d_e| m", "failed", "round", "worst class %"]
    head += ["overall %"]
    head += ["uncert./boundary", "rounds %", "policy s", "barrier s"]
    print(" | ".join(head))
    for r in out["seeds"]:
        lo, hi = r["rounds_percent_range"]
        cells = [str(r["policy_seed"]), str(r["barrier_seed"]), str(r["policy_best_step"])]
        cells += [f"{r['policy_mean_abs_d_e']:.3f}", f"{100 * r['policy_failed_share']:.1f} %"]
        cells += [f"{r['best_round']} of {r['rounds'] - 1}"]
        cells += [f"{r['certified_percent_worst_class']:.1f}"]
        cells += [f"{r['certified_percent_overall']:.1f}"]
        cells += [f"{r['uncertified']}/{r['boundary']}", f"{lo:.1f}–{hi:.1f}"]
        cells += [f"{r['policy_seconds']:.0f}", f"{r['barrier_seconds']:.0f}"]
        print(" | ".join(cells))
    print(f"{out['seconds']} s (load {out['load_average_1min_start']:.2f} at the start)")


if __name__ == "__main__":
    main()
