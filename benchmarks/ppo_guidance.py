"""Plain PPO vs barrier-guided PPO on the kinematic env (issue 16, paper Fig. 5b).

Both arms: the same PPO (:mod:`abfcert.learn.ppo`; 2×128 ReLU actor and critic), the same
number of updates and env steps, the same seeds, the same fixed evaluation set (32 initial
states from the training distribution and random tracks, drawn once). The guided arm runs the
barrier pipeline at the reduced size after K updates and every M updates after (its wall time
is not charged to the env-step budget) and starts a share ``p_cells`` of its episodes in the
boundary cells of that barrier's check.

Per run, at the end: the final policy's mean return on the evaluation set; the barrier
pipeline on the final policy at the same reduced size with one quick check (interval mode,
depth 0, near B = 0; its worst-class ε); the escape rate from that barrier — the share of 200
rollouts of 3 s (the env's loop, random tracks) from states uniform in {B ≥ 0} that reach
B < 0 or crash (:func:`abfcert.learn.ppo.escape_rate`).

Runs go one at a time in this process, seeds interleaved between the arms, the JSON rewritten
after each run (an interrupted benchmark keeps what finished). Writes
``benchmarks/results/ppo_guidance.json`` and ``benchmarks/results/ppo_guidance.png``.

    python benchmarks/ppo_guidance.py [--seeds 5] [--updates 300] [--n-steps 512] [--guide-after 150] [--refresh-every 50]

The defaults are the paper's budget before the first barrier (K = 150 updates), the shipped
``ppo_guidance.json`` (10 seeds per arm: these defaults, then ``--append --first-seed 5``);
``ppo_guidance_k25.json`` is the earlier small-budget run (``--updates 80 --guide-after 25
--refresh-every 25``, 10 seeds).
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
OUT = Path(
    os.environ.get("PPO_GUIDANCE_OUT", ROOT / "benchmarks" / "results" / "ppo_guidance.json")
)
FIG = OUT.with_suffix(".png")
GRID = (30, 30, 8)  # the reduced barrier grid (7,200 cells; the paper's 742,500)


def final_figures(block: dict[str, Any], g: Any, seed: int) -> dict[str, Any]:
    """ε of the final policy's barrier (reduced size, quick check) and the escape rate from it."""
    from abfcert.learn.instance import KINEMATIC
    from abfcert.learn.ppo import escape_rate, guide

    t = time.perf_counter()
    _, summary, _, data = guide(block, KINEMATIC, g, f"final-seed{seed}", 0, 2)
    return {
        "epsilon": summary["epsilon"],
        "certified_percent": None if summary["epsilon"] is None else 100 * (1 - summary["epsilon"]),
        "boundary_cells": summary["boundary_cells"],
        "uncertified_cells": summary["uncertified_cells"],
        "escape_rate": escape_rate(json.loads(data), KINEMATIC, seed=seed),
        "seconds": round(time.perf_counter() - t, 1),
    }


def run_one(arm: str, seed: int, args: argparse.Namespace) -> dict[str, Any]:
    from abfcert.learn import presets
    from abfcert.learn.instance import KINEMATIC
    from abfcert.learn.ppo import Guidance, PPOConfig, train_ppo

    cfg = PPOConfig(
        seed=seed,
        updates=args.updates,
        n_steps=args.n_steps,
        guided=arm == "guided",
        guide_after=args.guide_after,
        refresh_every=args.refresh_every,
        p_cells=args.p_cells,
        eval_every=args.eval_every,
    )
    g = Guidance(presets.toy(seed, 1).barrier, GRID, ROOT / "runs" / "ppo_guidance")
    t = time.perf_counter()
    block, log = train_ppo(cfg, KINEMATIC, g, show_progress=False)
    train_s = time.perf_counter() - t
    fin = final_figures(block, g, seed)
    return {
        "arm": arm,
        "seed": seed,
        "curve": log["curve"],
        "guidance_events": log["guidance_events"],
        "starts": log["starts"],
        "final_return": log["curve"][-1]["mean_return"],
        "final_failed_share": log["curve"][-1]["failed_share"],
        "final_barrier": fin,
        "train_seconds": round(train_s, 1),
    }


def band(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and the half width of its 95 % t interval, per column (seeds in rows)."""
    from scipy import stats

    n = values.shape[0]
    m = values.mean(axis=0)
    if n < 2:
        return m, np.zeros_like(m)
    return m, stats.t.ppf(0.975, n - 1) * values.std(axis=0, ddof=1) / np.sqrt(n)


def finite(v: float) -> float | None:
    """A statistic, or None where it is undefined (both samples constant)."""
    return float(v) if np.isfinite(v) else None


def compare(a: dict[int, float], b: dict[int, float], seed: int = 0) -> dict[str, Any]:
    """guided (``b``) − plain (``a``), values by seed: difference of means, Welch's t test, a
    bootstrap 95 % CI, and the paired t test over the seeds both arms ran (the arms are
    identical up to update K — same seeds, no guidance yet —, so seeds pair them)."""
    from scipy import stats

    x, y = np.array(list(b.values()), dtype=float), np.array(list(a.values()), dtype=float)
    out: dict[str, Any] = {"plain_mean": float(y.mean()), "guided_mean": float(x.mean())}
    out["difference"] = float(x.mean() - y.mean())
    if x.size >= 2 and y.size >= 2:
        t = stats.ttest_ind(x, y, equal_var=False)
        out["welch_t"], out["welch_p"] = finite(t.statistic), finite(t.pvalue)
        rng = np.random.default_rng(seed)
        boot = [rng.choice(x, x.size).mean() - rng.choice(y, y.size).mean() for _ in range(10_000)]
        out["bootstrap_ci95"] = [float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5))]
    both = sorted(set(a) & set(b))
    if len(both) >= 2:
        d = np.array([b[k] - a[k] for k in both])
        pt = stats.ttest_1samp(d, 0.0)
        out["paired_seeds"] = len(both)
        out["paired_t"], out["paired_p"] = finite(pt.statistic), finite(pt.pvalue)
    return out


def after(r: dict[str, Any], k: int) -> float:
    """The mean of a run's evaluation curve after update ``k`` (the area under the learning
    curve once guidance can act, per evaluation point)."""
    return float(np.mean([p["mean_return"] for p in r["curve"] if p["update"] > k]))


def summarise(runs: list[dict[str, Any]], k: int) -> dict[str, Any]:
    by = {a: [r for r in runs if r["arm"] == a] for a in ("plain", "guided")}
    out: dict[str, Any] = {"runs_per_arm": {a: len(v) for a, v in by.items()}}
    for key, get in (
        ("final_return", lambda r: r["final_return"]),
        ("mean_return_after_K", lambda r: after(r, k)),
        ("final_failed_share", lambda r: r["final_failed_share"]),
        ("epsilon", lambda r: r["final_barrier"]["epsilon"]),
        (
            "uncertified_share",
            lambda r: (
                r["final_barrier"]["uncertified_cells"]
                / max(1, r["final_barrier"]["boundary_cells"])
            ),
        ),
        ("escape_rate", lambda r: r["final_barrier"]["escape_rate"]),
    ):
        a = {r["seed"]: get(r) for r in by["plain"] if get(r) is not None}
        b = {r["seed"]: get(r) for r in by["guided"] if get(r) is not None}
        if a and b:
            out[key] = compare(a, b)
    out["note"] = note(out)
    return out


def fmt(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.2f}"


def note(s: dict[str, Any]) -> str:
    """Whether guidance helped on the final return, by how much, with what confidence."""
    r = s.get("final_return")
    if r is None or "bootstrap_ci95" not in r:
        return "too few runs for a comparison"
    lo, hi = r["bootstrap_ci95"]
    d = r["difference"]
    verdict = (
        "guidance helped"
        if lo > 0
        else "guidance hurt"
        if hi < 0
        else "no detectable effect of guidance (the 95 % CI of the difference contains 0)"
    )
    n = s["runs_per_arm"]
    return (
        f"final mean return, guided − plain: {d:+.1f} (plain {r['plain_mean']:.1f}, guided "
        f"{r['guided_mean']:.1f}; {n['plain']} vs {n['guided']} seeds; bootstrap 95 % CI "
        f"[{lo:+.1f}, {hi:+.1f}], Welch t = {fmt(r['welch_t'])}, p = {fmt(r['welch_p'])}; paired t = "
        f"{fmt(r.get('paired_t'))}, p = {fmt(r.get('paired_p'))}): {verdict}"
    )


def figure(runs: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=110)
    for arm, colour in (("plain", "tab:grey"), ("guided", "tab:blue")):
        rs = [r for r in runs if r["arm"] == arm]
        if not rs:
            continue
        x = np.array([p["update"] for p in rs[0]["curve"]])
        y = np.array([[p["mean_return"] for p in r["curve"]] for r in rs])
        m, h = band(y)
        ax.plot(x, m, color=colour, label=f"{arm} PPO ({len(rs)} seeds)")
        ax.fill_between(x, m - h, m + h, color=colour, alpha=0.25, linewidth=0)
    ev = [e["update"] for r in runs if r["arm"] == "guided" for e in r["guidance_events"]]
    for u in sorted(set(ev)):
        ax.axvline(u, color="tab:blue", linestyle=":", linewidth=0.8)
    ax.set_xlabel("PPO updates")
    ax.set_ylabel("mean return, fixed evaluation set")
    ax.set_title("Kinematic path tracking: mean and 95 % band over seeds")
    ax.legend(loc="lower right")
    fig.tight_layout()
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp)
    tmp.replace(path)


def write(doc: dict[str, Any]) -> None:
    tmp = OUT.with_suffix(".tmp")
    tmp.write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
    tmp.replace(OUT)


def main() -> None:
    import torch

    torch.set_num_threads(1)
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument(
        "--first-seed",
        type=int,
        default=0,
        help="with --append: add seeds first-seed … first-seed + seeds − 1 to the JSON's runs",
    )
    ap.add_argument("--append", action="store_true", help="keep the JSON's finished runs")
    ap.add_argument("--updates", type=int, default=300)
    ap.add_argument("--n-steps", type=int, default=512)
    ap.add_argument("--guide-after", type=int, default=150)
    ap.add_argument("--refresh-every", type=int, default=50)
    ap.add_argument("--p-cells", type=float, default=0.3)
    ap.add_argument("--eval-every", type=int, default=5)
    ap.add_argument(
        "--summarise-only",
        action="store_true",
        help="recompute the summary and the figure from the JSON's runs (no training)",
    )
    args = ap.parse_args()
    if args.summarise_only:
        doc = json.loads(OUT.read_text())
        doc["summary"] = summarise(doc["runs"], doc["budget"]["guide_after_K"])
        write(doc)
        figure(doc["runs"], FIG)
        print(json.dumps(doc["summary"], indent=1))
        return
    t0 = time.perf_counter()
    runs: list[dict[str, Any]] = json.loads(OUT.read_text())["runs"] if args.append else []
    done = {(r["arm"], r["seed"]) for r in runs}
    doc: dict[str, Any] = {}
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        for arm in ("plain", "guided"):
            if (arm, seed) in done:
                continue
            r = run_one(arm, seed, args)
            runs.append(r)
            fb = r["final_barrier"]
            print(
                f"{arm:6s} seed {seed}: final return {r['final_return']:8.1f}, failed "
                f"{r['final_failed_share']:.0%}, ε {fb['epsilon']}, escape {fb['escape_rate']:.1%} "
                f"({r['train_seconds']:.0f} s + {fb['seconds']:.0f} s; load {os.getloadavg()[0]:.1f})",
                flush=True,
            )
            doc = {
                "issue": 16,
                "system": "kinematic",
                "budget": {
                    "updates": args.updates,
                    "env_steps_per_update": args.n_steps,
                    "env_steps": args.updates * args.n_steps,
                    "guide_after_K": args.guide_after,
                    "refresh_every_M": args.refresh_every,
                    "p_cells": args.p_cells,
                    "p_uncertified": 0.5,
                    "barrier": "presets.toy kinematic barrier (600 safe + 600 kNN unsafe states, "
                    "64 tanh units, 2 adversarial rounds) on a 30×30×8 grid; check depth 0 (no "
                    "refinement) for the resets and the final ε",
                    "evaluation": "32 fixed initial states from the training distribution, "
                    "500 steps, random tracks (seed 12345)",
                },
                "wall_seconds_last_invocation": round(time.perf_counter() - t0, 1),
                "run_seconds_total": round(
                    sum(r["train_seconds"] + r["final_barrier"]["seconds"] for r in runs), 1
                ),
                "load_average_end": os.getloadavg()[0],
                "summary": summarise(runs, args.guide_after),
                "runs": runs,
            }
            write(doc)
            figure(runs, FIG)
    s = doc["summary"]
    print(json.dumps(s, indent=1))


if __name__ == "__main__":
    main()
