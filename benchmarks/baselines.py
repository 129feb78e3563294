"""Neural vs Stanley vs linear MPC on the shipped kinematic and dynamic candidates (paper
Figs. 4 and 5a): per controller the share of trajectories that leave the *neural* policy's
barrier {B ≥ 0} (the paper's escape rate) and that reach the unsafe set, under random and
greedy worst-case curvature, with Wilson 95 % intervals; tracking on the fixed evaluation path;
the wall time of one control decision (MPC: one OSQP solve, measured here, never asserted).

Initial states: uniform over the barrier's domain × the hidden box, kept where B ≥ 0
(``abfcert evaluate``'s default). The neural and Stanley runs use ``--n`` (1,000) trajectories;
MPC, one QP per state and step (three with the worst-case adversary, which tries both
curvature extremes), uses ``--n-mpc`` — its initial states are a different draw of the same
distribution (same seed, smaller rejection batches).

Prints a table and writes ``benchmarks/results/baselines.json``. Single-threaded BLAS.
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

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "baselines.json"
ROWS = {
    "kinematic": ROOT / "certificates" / "kinematic" / "candidate.json",
    "dynamic": ROOT / "certificates" / "dynamic" / "candidate.json",
}


def _row(system: str, c: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {"system": system, "controller": c["name"]}
    for sc in c["scenarios"]:
        for what in ("escaped", "unsafe"):
            r = sc[what]
            out[f"{what}_{sc['kappa']}"] = {
                k: r[k] for k in ("count", "n", "share", "ci_low", "ci_high")
            }
    out["tracking"] = c["tracking"]
    out["solve_ms"] = {k: 1e3 * c["solve_times"][k] for k in ("median", "p95", "max")}
    out["solver_failures"] = c["solve_times"]["failures"]
    out["description"] = c["description"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--n-mpc", type=int, default=60)
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--systems", default="kinematic,dynamic")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args()

    from abfcert.learn.evaluate import evaluate
    from abfcert.schema import load_candidate

    rows, runs = [], {}
    t0 = time.monotonic()
    for system in args.systems.split(","):
        data = ROWS[system].read_bytes()
        cand = load_candidate(data)
        for names, n in (("neural,stanley,stanley_noff", args.n), ("mpc", args.n_mpc)):
            t = time.monotonic()
            ev, _ = evaluate(
                cand, data, names.split(","), n=n, seconds=args.seconds, seed=args.seed,
                show=not args.quiet,
            )  # fmt: skip
            doc = ev.model_dump(mode="json")
            runs[f"{system}:{names}"] = {"wall_seconds": round(time.monotonic() - t, 1)}
            rows += [_row(system, c) for c in doc["controllers"]]
    print(
        f"{'system':9} {'controller':13} {'escape random':>22} {'escape worst':>22} "
        f"{'unsafe w':>9} {'mean|d_e|':>9} {'max|d_e|':>8} {'ms/step':>8}"
    )
    for r in rows:

        def pct(x: dict[str, Any]) -> str:
            return f"{x['count']}/{x['n']} [{100 * x['ci_low']:.1f},{100 * x['ci_high']:.1f}]%"

        print(
            f"{r['system']:9} {r['controller']:13} {pct(r['escaped_random']):>22} "
            f"{pct(r['escaped_worst']):>22} {r['unsafe_worst']['count']:>9} "
            f"{r['tracking']['mean_abs_d_e']:9.3f} {r['tracking']['max_abs_d_e']:8.3f} "
            f"{r['solve_ms']['median']:8.3f}"
        )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    doc = {
        "benchmark": "baselines",
        "settings": vars(args),
        "load_average": os.getloadavg(),
        "rows": rows,
        "runs": runs,
        "wall_seconds": round(time.monotonic() - t0, 1),
    }
    OUT.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
