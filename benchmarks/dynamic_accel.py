"""How large is ẍ over the observed dimensions along the dynamic row's closed loop (issue 11)?

The sampled mode bloats every finite-difference velocity by L Δt with L ≥ ‖ẍ‖ over the
observed dimensions (the paper's formula, one L for all of them). The checker can only compare
L with max |J f̂ · f̂| of its answers, and under partial observation J's columns are over the
observed dimensions: the hidden states' part of ẍ (ṙ in θ̈_e) is not in it. This measures ẍ
directly, per component, on the continuous closed loop ẋ = f(x, sat(g(x, κ)), κ) with the
shipped policy: RK4 at h = 1 ms with the control recomputed at every stage, κ held at each
extreme, 1.5 s from the initial set and from the box the barrier's recorded states come from;
ẍ_j ≈ (f_j(x_{t+1}) − f_j(x_t)) / h, stopping a run when it leaves the domain or the unsafe
set is reached.

Prints a table and writes ``benchmarks/results/dynamic_accel.json``.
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
OUT = ROOT / "benchmarks" / "results" / "dynamic_accel.json"
CANDIDATE = ROOT / "certificates" / "dynamic" / "candidate.json"  # its controller: the policy


def second_derivatives(
    loop: Any, starts: np.ndarray, kappa: float, steps: int, h: float
) -> np.ndarray:
    """|ẍ| of (d_e, θ_e) at every step of every live run of the continuous closed loop
    (:class:`abfcert.learn.consistency.Loop`, κ held), shape (K, 2)."""
    from abfcert.learn.instance import DYNAMIC

    k = np.full(starts.shape[0], kappa)
    x = np.array(starts, dtype=np.float64)
    alive = DYNAMIC.in_domain(x) & ~DYNAMIC.unsafe(x)
    fx = loop.field(x, k)
    out = []
    for _ in range(steps):
        x = loop.step(x, k, h)
        f_next = loop.field(x, k)
        alive &= DYNAMIC.in_domain(x) & ~DYNAMIC.unsafe(x)
        out.append(np.abs(f_next[alive, :2] - fx[alive, :2]) / h)
        fx = f_next
    return np.concatenate(out)


def main() -> None:
    from abfcert.learn.consistency import Loop
    from abfcert.learn.instance import DYNAMIC
    from abfcert.learn.presets import DYNAMIC_SAMPLED, DYNAMIC_SYNTHESIS_WIDE

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--starts", type=int, default=300, help="per box and κ extreme")
    ap.add_argument("--seconds", type=float, default=1.5)
    ap.add_argument("--out", type=Path, default=OUT)
    a = ap.parse_args()
    h = 1e-3
    loop = Loop(json.loads(CANDIDATE.read_text()), DYNAMIC)
    rng = np.random.default_rng(0)
    boxes = {
        "initial set": (DYNAMIC.initial_lo, DYNAMIC.initial_hi),
        "synthesis box": DYNAMIC_SYNTHESIS_WIDE,
    }
    t0 = time.perf_counter()
    rows = []
    for name, (lo, hi) in boxes.items():
        for kappa in (DYNAMIC.kappa[0], DYNAMIC.kappa[1]):
            starts = rng.uniform(lo, hi, size=(a.starts, 5))
            dd = second_derivatives(loop, starts, kappa, round(a.seconds / h), h)
            rows.append(
                {
                    "box": name,
                    "kappa": kappa,
                    "samples": int(dd.shape[0]),
                    "max": [float(v) for v in dd.max(axis=0)],
                    "p99_9": [float(v) for v in np.percentile(dd, 99.9, axis=0)],
                }
            )
    worst = np.max([r["max"] for r in rows], axis=0)
    res = {
        "dims": ["d_e", "theta_e"],
        "h": h,
        "seconds": a.seconds,
        "starts_per_case": a.starts,
        "preset_accel_bound": dict(DYNAMIC_SAMPLED)["accel_bound"],
        "preset_accel_bound_per_dim": list(dict(DYNAMIC_SAMPLED)["accel_bound_per_dim"]),
        "rows": rows,
        "max_over_all": [float(v) for v in worst],
        "wall_seconds": round(time.perf_counter() - t0, 1),
    }
    print(f"{'box':15} {'κ':>6} {'samples':>9}  max |d̈_e|  max |θ̈_e|  p99.9 d̈_e  p99.9 θ̈_e")
    for r in rows:
        print(
            f"{r['box']:15} {r['kappa']:+6.2f} {r['samples']:9,}  {r['max'][0]:9.2f}  "
            f"{r['max'][1]:9.2f}  {r['p99_9'][0]:10.2f}  {r['p99_9'][1]:10.2f}"
        )
    print(
        f"largest: d̈_e {worst[0]:.2f}, θ̈_e {worst[1]:.2f} (the preset's L_j: "
        f"{', '.join(f'{v:g}' for v in res['preset_accel_bound_per_dim'])}; its one L: "
        f"{res['preset_accel_bound']:g}); {res['wall_seconds']} s"
    )
    a.out.write_text(json.dumps(res, indent=1) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
