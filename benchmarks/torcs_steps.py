"""Lock-step throughput of real TORCS: one session, two at once, and the gymnasium env.

Writes ``benchmarks/results/torcs_steps.json``. Target: >= 20,000 steps/s for one session on
a quiet machine (the load average at the start is recorded, since the cores are shared).

    python benchmarks/torcs_steps.py [--steps 20000]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import time
from pathlib import Path

import numpy as np

from abfcert.torcs.bridge import Session
from abfcert.torcs.protocol import S
from abfcert.torcs.race import Race

OUT = Path(__file__).resolve().parent / "results" / "torcs_steps.json"


D_E, THETA_E, V_X = S["d_e"], S["theta_e"], S["v_x"]


def session_rate(steps: int, start: float = 100.0) -> float:
    """Bridge steps per second, launch excluded; a proportional law keeps the car on the
    road at about 20 m/s (its cost, ~1 µs a step, is included)."""
    with Session(Race(distance_to_start=start)) as s:
        x = s.state
        t0 = time.perf_counter()
        for _ in range(steps):
            steer = max(-1.0, min(1.0, -1.5 * x[THETA_E] - 0.15 * x[D_E]))
            accel = max(0.0, min(1.0, 0.5 * (20.0 - x[V_X])))
            x = s.step(steer, accel)
        return steps / (time.perf_counter() - t0)


def _worker(args: tuple[int, float]) -> float:
    return session_rate(*args)


def env_rate(steps: int) -> float:
    from abfcert.torcs.env import TorcsPathTrackingEnv

    env = TorcsPathTrackingEnv(reset_mode="state", max_steps=10**9)
    try:
        env.reset(seed=0)
        done, t0 = 0, time.perf_counter()
        while done < steps:
            x = env.raw_state
            steer = np.clip(-1.5 * x[THETA_E] - 0.15 * x[D_E], -1.0, 1.0)
            a = np.array([steer, np.clip(0.5 * (20.0 - x[V_X]), -1.0, 1.0)], dtype=np.float32)
            _, _, terminated, truncated, _ = env.step(a)
            done += 1
            if terminated or truncated:
                env.reset()
        return steps / (time.perf_counter() - t0)
    finally:
        env.close()


def launch_seconds(n: int = 5) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        with Session():
            pass
    return (time.perf_counter() - t0) / n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20_000)
    args = ap.parse_args()
    load = os.getloadavg()
    one = [session_rate(args.steps) for _ in range(3)]
    with mp.get_context("spawn").Pool(2) as pool:
        t0 = time.perf_counter()
        two = pool.map(_worker, [(args.steps, 100.0), (args.steps, 500.0)])
        wall = time.perf_counter() - t0
    result = {
        "steps": args.steps,
        "one_session_steps_per_s": max(one),
        "one_session_runs_steps_per_s": one,
        "two_sessions_each_steps_per_s": two,
        "two_sessions_total_steps_per_s": sum(two),
        "two_sessions_wall_s_including_launch": wall,
        "env_steps_per_s": env_rate(args.steps // 2),
        "launch_to_first_state_s": launch_seconds(),
        "target_one_session_steps_per_s": 20_000,
        "load_average_at_start": list(load),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=1) + "\n")
    print(
        f"one session: {result['one_session_steps_per_s']:,.0f} steps/s; two at once: "
        f"{two[0]:,.0f} + {two[1]:,.0f} steps/s; env: {result['env_steps_per_s']:,.0f} steps/s; "
        f"launch {result['launch_to_first_state_s'] * 1000:.0f} ms (load {load[0]:.2f})"
    )
    print(f"-> {OUT}")


if __name__ == "__main__":
    main()
