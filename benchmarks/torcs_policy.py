"""Lap statistics of the shipped TORCS policy at 20 m/s.

Drives ``certificates/torcs/policy.json`` (or ``--policy``) for ``--laps`` laps from each of
``--starts`` grid positions spread over the lap and writes
``benchmarks/results/torcs_policy.json``: mean |d_e|, mean |θ_e|, lap completion rate,
damage, speed and steering chatter, per run and overall.

    python benchmarks/torcs_policy.py [--laps 2] [--starts 4]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from abfcert.torcs.bridge import Session
from abfcert.torcs.evaluate import drive_laps, policy_actor, summarise
from abfcert.torcs.policy import load
from abfcert.torcs.protocol import S
from abfcert.torcs.race import Race, grid_starts

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "torcs_policy.json"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", type=Path, default=ROOT / "certificates" / "torcs" / "policy.json")
    ap.add_argument("--track", default="g-track-1")
    ap.add_argument("--laps", type=int, default=2)
    ap.add_argument("--starts", type=int, default=4)
    args = ap.parse_args()
    actor = policy_actor(load(args.policy))
    with Session(Race(track=args.track)) as s:
        length = float(s.state[S["track_length"]])
    t0 = time.perf_counter()
    runs = []
    for start in grid_starts(length, args.starts):
        run = drive_laps(actor, track=args.track, start=start, laps=args.laps)
        print(
            f"start {start:7.1f} m: {run.laps_completed}/{args.laps} laps, mean |d_e| "
            f"{run.mean_abs_d_e:.3f} m, mean |θ_e| {run.mean_abs_theta_e:.4f} rad, "
            f"v {run.mean_speed:.2f} m/s, damage {run.damage:g}, ended {run.ended}"
        )
        runs.append(run)
    summary = {
        "policy": str(args.policy.relative_to(ROOT))
        if args.policy.is_relative_to(ROOT)
        else str(args.policy),
        "track": args.track,
        "track_length_m": length,
        "target_speed_mps": 20.0,
        "wall_s": time.perf_counter() - t0,
        **summarise(runs),
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(summary, indent=1) + "\n")
    print(
        f"laps {summary['laps_completed']}/{summary['laps_attempted']} "
        f"({summary['lap_completion_rate']:.0%}), mean |d_e| {summary['mean_abs_d_e_m']:.3f} m, "
        f"mean |θ_e| {summary['mean_abs_theta_e_rad']:.4f} rad, max damage "
        f"{summary['max_damage']:g} -> {OUT}"
    )


if __name__ == "__main__":
    main()
