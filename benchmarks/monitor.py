"""The runtime safety monitor: build time, lookup throughput, alert lead times, false alarms.

Two kinematic monitors on the paper-size grid (150 × 150 × 33 = 742,500 cells, N = 50 periods
of Δt = 0.01 s), each built by the real CLI in a subprocess (wall time and peak memory as a user
sees them):

* ``shipped``: ``certificates/kinematic/certificate.json`` — a proved *barrier* for the
  continuous loop, so it has no leaks; the monitor's danger is then its outside cells only;
* ``leaky``: ``certificates/kinematic/deployed.candidate.json`` — the same policy and barrier
  certified for the loop as deployed (sample-and-hold every 0.01 s, the network in float32),
  checked here; it leaves undecided boundary cells in small leaking regions — a real leaky
  certificate, nothing planted.

Throughput: ``check_many`` on 10⁶ random states and ``check`` called 10⁵ times (one process).
Lead times and false alarms: trajectories of the deployed loop (RK4, 10 sub-steps a period)
for 4 s, from states the monitor rates safe for the whole horizon and from any state it does
not rate dangerous, under random curvature and under a greedy adversary steering towards the
nearest leak; on those whose path touches a leaking cell, the time from the start of the alert
that precedes it to the touch (trajectories alerting from their start are counted apart: their
lead time is censored); on the others, the share that ever alerted (the false-alarm rate;
alerts in the last N steps are not judged). The same on the planted 2-D ``drift`` system of the
tests, whose every trajectory drifts into its leaking half. Prints a summary and
writes benchmarks/results/monitor.json.
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "monitor.json"
KIN = ROOT / "certificates" / "kinematic"
sys.path.insert(0, str(ROOT))

from abfcert.check.decisions import decode_decisions  # noqa: E402
from abfcert.check.problem import Problem, compile_candidate  # noqa: E402
from abfcert.check.status import UNDECIDED, VIOLATION  # noqa: E402
from abfcert.monitor import Monitor  # noqa: E402
from abfcert.monitor.simulate import Disturbance, descent_rule, random_rule, simulate  # noqa: E402
from abfcert.schema import load_candidate  # noqa: E402
from abfcert.schema.certificate import Predicate  # noqa: E402


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _cli(args: list[str]) -> tuple[float, float, float]:
    """Wall seconds, CPU seconds (the process and its workers) and peak RSS (MB, the largest
    of this script's children so far) of one CLI run."""
    t, c = time.perf_counter(), _cpu()
    res = subprocess.run(
        [sys.executable, "-m", "abfcert", *args], capture_output=True, text=True, cwd=ROOT
    )
    wall, cpu = time.perf_counter() - t, _cpu() - c
    if res.returncode not in (0, 1):
        raise SystemExit(f"abfcert {' '.join(args)} failed:\n{res.stdout}\n{res.stderr}")
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    return round(wall, 2), round(cpu, 2), round(peak, 1)


def _predicate(path: Path) -> dict[str, Any]:
    env = json.loads(path.read_bytes())
    return json.loads(base64.b64decode(env["payload"]))["predicate"]  # type: ignore[no-any-return]


def _build(cert: Path, cand: Path, out: Path, workers: int, depth: int = 1) -> dict[str, Any]:
    wall, cpu, rss = _cli(
        ["monitor", "build", str(cert), "--candidate", str(cand), "--steps", "50", "--dt",
         "0.01", "-o", str(out), "--workers", str(workers), "--refine-depth", str(depth),
         "--quiet"]
    )  # fmt: skip
    p = _predicate(out)
    c = p["counts"]
    inside = c["safe_for_horizon"] + c["may_reach"]
    return {
        "refine_depth": depth,
        "wall_seconds": wall,
        "cpu_seconds": cpu,
        "peak_rss_mb": rss,
        "stages_seconds": p["timings"]["stages"],
        "monitor_grid": p["grid"]["monitor_cells"],
        "refine": p["grid"]["refine"],
        "sub_cells_not_dangerous": inside,
        "safe_for_horizon_share": round(c["safe_for_horizon"] / inside, 4),
        "boxes": c["boxes"],
        "failed_boxes": c["failed_boxes"],
        "file_bytes": out.stat().st_size,
    }


def _throughput(mon: Monitor, seed: int) -> dict[str, float]:
    rng = np.random.default_rng(seed)
    lo = np.array([e[0] for e in mon.grid.edges])
    hi = np.array([e[-1] for e in mon.grid.edges])
    xs = rng.uniform(lo, hi, (1_000_000, lo.size))
    best = np.inf
    for _ in range(5):
        t = time.perf_counter()
        mon.check_many(xs)
        best = min(best, time.perf_counter() - t)
    rows = xs[:100_000].tolist()
    single = np.inf
    for _ in range(3):
        t = time.perf_counter()
        for x in rows:
            mon.check(x)
        single = min(single, time.perf_counter() - t)
    return {
        "check_many_states_per_second": round(1e6 / best),
        "check_calls_per_second": round(1e5 / single),
    }


def _touching(mask: np.ndarray, mon: Monitor, pts: np.ndarray) -> np.ndarray:
    """Points in (the closed box of) a cell of ``mask`` on the monitor's grid, or outside it."""
    d = pts.shape[1]
    inside = np.isfinite(pts).all(axis=1)
    ks = []
    for a, e in enumerate(mon.grid.edges):
        inside &= (pts[:, a] >= e[0]) & (pts[:, a] <= e[-1])
        ks.append(
            [np.searchsorted(e[1:-1], pts[:, a], side=s) for s in ("left", "right")]  # type: ignore[call-overload]
        )
    out = np.zeros(pts.shape[0], dtype=bool)
    for corner in range(1 << d):
        idx = tuple(np.clip(ks[a][(corner >> a) & 1], 0, n - 1) for a, n in enumerate(mon.shape))
        out |= inside & mask[idx]
    return out | ~inside


def _campaign(
    mon: Monitor, p: Problem, leak: np.ndarray, x0: np.ndarray, rule: Disturbance, periods: int
) -> dict[str, Any]:
    sub = 10
    sim = simulate(p, x0, periods, mon.dt, rule, substeps=sub)
    m, q, d = sim.path.shape
    hit = _touching(leak, mon, sim.path.reshape(-1, d)).reshape(m, q)
    danger = _touching(mon.levels == 0, mon, sim.path.reshape(-1, d)).reshape(m, q)
    alert = mon.check_many(sim.samples.reshape(-1, d)).alert.reshape(m, periods + 1)
    steps = mon.check_many(sim.samples.reshape(-1, d)).steps.reshape(m, periods + 1)
    reach = hit.any(axis=1)
    leads, censored, broken = [], 0, 0
    for i in np.flatnonzero(reach):
        k = int(np.argmax(hit[i]))  # first path point touching a leak
        j = (k - 1) // sub  # the last sampling instant at or before it
        start = j
        while start > 0 and alert[i, start - 1]:
            start -= 1
        if start == 0 and alert[i, 0]:
            censored += 1  # alerting from the start: the lead time is at least k/sub periods
        else:
            leads.append(k / sub - start)
        broken += int((steps[i, : j + 1] >= (k / sub - np.arange(j + 1))).any())
    judged = ~reach
    n = mon.steps
    false = alert[judged, : periods + 1 - n].any(axis=1)
    lead = np.array(leads) * mon.dt
    return {
        "trajectories": int(m),
        "reach_a_leak": int(reach.sum()),
        "touch_other_danger_only": int((danger.any(axis=1) & ~reach).sum()),
        "lead_seconds": _quantiles(lead),
        "alerting_from_the_start": censored,
        "promises_broken": broken,
        "no_leak_trajectories": int(judged.sum()),
        "false_alarm_rate": round(float(false.mean()), 4) if judged.any() else None,
        "alerting_state_share_without_leak": round(
            float(alert[judged, : periods + 1 - n].mean()), 4
        )
        if judged.any()
        else None,
    }


def _quantiles(x: np.ndarray) -> dict[str, float] | None:
    if x.size == 0:
        return None
    q = np.percentile(x, [0, 5, 50, 95, 100])
    return dict(
        zip(("min", "p5", "median", "p95", "max"), (round(float(v), 3) for v in q), strict=True)
    )


def _starts(mon: Monitor, n: int, rng: np.random.Generator, safe_only: bool) -> np.ndarray:
    lv = mon.levels.ravel()
    pool = np.flatnonzero(lv == mon.steps + 1) if safe_only else np.flatnonzero(lv > 0)
    lo, hi = mon.grid.boxes(rng.choice(pool, n))
    return lo + rng.random(lo.shape) * (hi - lo)


def _leads(
    mon: Monitor, cand: bytes, cert: bytes, n: int, periods: int, seed: int
) -> dict[str, Any]:
    """Campaigns from safe-for-N starts and from any start not dangerous, random and
    adversarial disturbances."""
    p = compile_candidate(load_candidate(cand))
    env = json.loads(cert)
    pred = Predicate.model_validate(json.loads(base64.b64decode(env["payload"]))["predicate"])
    status = decode_decisions(pred.decisions, pred.grid.total)
    leak = mon.mesh.upsample(np.isin(status, (UNDECIDED, VIOLATION))).reshape(mon.shape)
    l_lo, l_hi = mon.grid.boxes(np.flatnonzero(leak.ravel()))
    centres = 0.5 * (l_lo + l_hi)
    scale = np.array([e[-1] - e[0] for e in mon.grid.edges])
    out: dict[str, Any] = {"periods": periods}
    for safe_only in (True, False):
        rng = np.random.default_rng(seed)
        x0 = _starts(mon, n, rng, safe_only)
        near = np.argmin((((x0[:, None, :] - centres[None]) / scale) ** 2).sum(axis=2), axis=1)
        name = "from_safe_for_the_horizon" if safe_only else "from_anywhere_not_dangerous"
        out[name] = {
            "random_disturbance": _campaign(mon, p, leak, x0, random_rule(p, seed), periods),
            "adversarial_disturbance": _campaign(
                mon, p, leak, x0, descent_rule(p, centres[near]), periods
            ),
        }
    return out


def _planted(n: int, seed: int) -> dict[str, Any]:
    """The 2-D drift system of the tests (every trajectory drifts into the leaking half)."""
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

    from tests.builders import to_bytes
    from tests.monitor import systems
    from tests.monitor.conftest import build, certify

    key = Ed25519PrivateKey.generate()
    cand = to_bytes(systems.drift())
    cert = certify(cand, key)
    mon = Monitor.from_bytes(build(cand, cert, key, dt=0.05, steps=20), [key.public_key()])
    res = _leads(mon, cand, cert, n, 140, seed)
    res["system"] = "tests/monitor/systems.py drift: N = 20 periods of 0.05 s"
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--trajectories", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    load0 = os.getloadavg()[0]
    res: dict[str, Any] = {"horizon_steps": 50, "dt": 0.01}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        shipped = (KIN / "certificate.json", KIN / "candidate.json")
        res["shipped"] = {
            "certificate": "certificates/kinematic/certificate.json (proved barrier, no leaks)",
            **_build(*shipped, tmp / "m1.json", args.workers),
            "without_refinement": _build(*shipped, tmp / "m0.json", args.workers, depth=0),
        }
        cand = KIN / "deployed.candidate.json"
        cert = tmp / "deployed.cert.json"
        wall, _, _ = _cli(
            ["check", str(cand), "-o", str(cert), "--workers", str(args.workers), "--quiet"]
        )
        cp = _predicate(cert)
        res["leaky"] = {
            "certificate": "certificates/kinematic/deployed.candidate.json (sample-and-hold "
            "every 0.01 s, float32 network), checked by this script",
            "check_wall_seconds": wall,
            "certificate_counts": {
                k: cp["counts"][k] for k in ("boundary", "certified", "undecided", "violation")
            },
            "leaking_regions": cp["regions_total"],
            "verdict": f"{cp['verdict']['evidence']} {cp['verdict']['klass']}",
            **_build(cert, cand, tmp / "m2.json", args.workers),
        }
        mon = Monitor.load(tmp / "m2.json")
        res["throughput"] = _throughput(mon, args.seed)
        t = time.perf_counter()
        res["leaky"]["trajectories"] = _leads(
            mon, cand.read_bytes(), cert.read_bytes(), args.trajectories, 400, args.seed
        )
        res["leaky"]["trajectories"]["seconds"] = round(time.perf_counter() - t, 1)
    res["planted_2d_drift"] = _planted(args.trajectories, args.seed)
    res["load_average_1min"] = {"start": round(load0, 2), "end": round(os.getloadavg()[0], 2)}
    res["machine"] = (
        f"{platform.machine()}, {os.cpu_count()} cpus, python {platform.python_version()}"
    )
    res["note"] = (
        "wall times on a 2-core machine shared with other jobs (see the load averages): CPU "
        "seconds (build process and its workers) are the load-independent figure; the "
        "stage times are wall seconds inside the build"
    )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(res, indent=1, ensure_ascii=False) + "\n")
    print(json.dumps(res, indent=1, ensure_ascii=False))


if __name__ == "__main__":
    main()
