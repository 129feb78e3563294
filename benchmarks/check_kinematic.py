"""A full `abfcert check` of a paper-size kinematic candidate, interval and sampled mode.

742,500 cells (150 × 150 × 33), barrier 1×256 tanh, controller 2×128 ReLU, κ ∈ [−0.01, 0.01].
Interval mode with adaptive refinement (the default), beside the old fixed depth 2 (what
adaptivity costs); the deployed loop (`certificates/kinematic/deployed.candidate.json`:
sample-and-hold at 0.01 s, float32 policy); sampled mode without refinement, as in the
paper, with transitions from the built-in equations driver (emit queries → drive → check).
The candidate is ``certificates/kinematic/candidate.json`` when it exists (the learner's),
else the seeded synthetic stand-in of ``benchmarks/synthetic.py``. Each run is a subprocess of
the real CLI, so wall time and peak memory are what a user sees. Prints a table and writes
benchmarks/results/check_kinematic.json.
"""

from __future__ import annotations

import argparse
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

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "check_kinematic.json"


def _candidate(tmp: Path, cells: tuple[int, int, int]) -> tuple[Path, str]:
    shipped = ROOT / "certificates" / "kinematic" / "candidate.json"
    if shipped.is_file() and cells == (150, 150, 33):
        return shipped, "certificates/kinematic/candidate.json"
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from synthetic import build

    path = tmp / "synthetic.json"
    path.write_bytes(build(cells=cells))
    return path, "benchmarks/synthetic.py (seed 0)"


def _run(args: list[str]) -> tuple[float, float, subprocess.CompletedProcess[str]]:
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t = time.perf_counter()
    res = subprocess.run(
        [sys.executable, "-m", "abfcert", *args], capture_output=True, text=True, cwd=ROOT
    )
    wall = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    if res.returncode not in (0, 1):
        raise SystemExit(f"abfcert {' '.join(args)} failed:\n{res.stdout}\n{res.stderr}")
    return wall, max(peak, before) / 1024.0, res


def _predicate(cert: Path) -> dict[str, Any]:
    import base64

    env = json.loads(cert.read_bytes())
    return json.loads(base64.b64decode(env["payload"]))["predicate"]  # type: ignore[no-any-return]


def _epsilon(cert: Path) -> tuple[float | None, str]:
    pred = _predicate(cert)
    return pred["epsilon"][
        "verdict_value"
    ], f"{pred['verdict']['evidence']} {pred['verdict']['klass']}"


def adaptivity(cand: Path, tmp: Path, workers: int) -> dict[str, object]:
    """What adaptive refinement costs on a candidate: the default (adaptive) check beside the
    old fixed depth 2 — wall time, leaves examined, and whether the decisions are the same."""
    out: dict[str, object] = {}
    for name, extra in (("adaptive", []), ("depth_2", ["--depth", "2"])):
        cert = tmp / f"{name}.json"
        wall, _, _ = _run(
            ["check", str(cand), "-o", str(cert), "--workers", str(workers), "--quiet", *extra]
        )
        p = _predicate(cert)
        ref = p.get("refinement") or {}
        out[name] = {
            "wall_seconds": round(wall, 2),
            "cells_stage_seconds": p["timings"]["stages"].get("cells"),
            "leaves_examined": p["grid"]["leaves_examined"],
            "open_cells": ref.get("open_cells"),
            "depth_needed": ref.get("depth_needed"),
            "budget_exhausted": ref.get("budget_exhausted"),
            "verdict": p["verdict"].get("summary") or p["verdict"]["klass"],
            "decisions_sha256": p["digests"]["decisions_sha256"],
            "bounds_sha256": p["digests"]["bounds_sha256"],
        }
    a, b = out["adaptive"], out["depth_2"]
    assert isinstance(a, dict) and isinstance(b, dict)
    out["same_decisions"] = a["decisions_sha256"] == b["decisions_sha256"]
    out["same_bounds"] = a["bounds_sha256"] == b["bounds_sha256"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, nargs=3, default=[150, 150, 33])
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--skip-sampled", action="store_true")
    ap.add_argument("--skip-adaptivity", action="store_true")
    ap.add_argument("--skip-zoh", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        cand, source = _candidate(tmp, tuple(args.cells))
        n = args.cells[0] * args.cells[1] * args.cells[2]
        cert = tmp / "interval.json"
        wall, rss, _ = _run(
            ["check", str(cand), "-o", str(cert), "--workers", str(args.workers), "--quiet"]
        )
        eps_i, verdict_i = _epsilon(cert)
        pred_i = _predicate(cert)
        res: dict[str, object] = {
            "candidate": source,
            "cells": n,
            "workers": args.workers,
            "wall_seconds": round(wall, 2),
            "peak_rss_mb": round(rss, 1),
            "cells_per_second": round(n / wall),
            "epsilon_interval": eps_i,
            "verdict_interval": verdict_i,
            "decisions_sha256": pred_i["digests"]["decisions_sha256"],
            "leaves_examined": pred_i["grid"]["leaves_examined"],
            "refinement": pred_i.get("refinement"),
        }
        deployed = ROOT / "certificates" / "kinematic" / "deployed.candidate.json"
        if not args.skip_zoh and deployed.is_file() and source.startswith("certificates/"):
            zcert = tmp / "deployed.json"
            w_z, rss_z, _ = _run(
                [
                    "check",
                    str(deployed),
                    "-o",
                    str(zcert),
                    "--workers",
                    str(args.workers),
                    "--quiet",
                ]
            )
            pz = _predicate(zcert)
            res.update(
                {
                    "epsilon_zoh": pz["epsilon"]["verdict_value"],
                    "epsilon_zoh_per_class": {
                        k["dim"]: k["epsilon"] for k in pz["epsilon"]["per_class"]
                    },
                    "verdict_zoh": pz["verdict"].get("summary"),
                    "seconds_zoh": round(w_z, 2),
                    "zoh_over_continuous": round(w_z / wall, 2),
                    "zoh_peak_rss_mb": round(rss_z, 1),
                    "zoh_loop": "sample-and-hold 0.01 s, float32 controller",
                    "zoh_refinement": pz.get("refinement"),
                }
            )
        if not args.skip_adaptivity:
            res["adaptivity"] = {
                "kinematic": adaptivity(cand, tmp, args.workers),
                "example": adaptivity(
                    ROOT / "certificates" / "example" / "candidate.json", tmp, args.workers
                ),
            }
        if not args.skip_sampled:
            c = json.loads(cand.read_bytes())
            c["mode"] = {
                "kind": "sampled",
                "sampled": c.get("mode", {}).get("sampled")
                or {
                    "dt": 0.01,
                    "jacobian_step": 0.001,
                    "accel_bound": 5.0,
                    "second_order_bound": 10.0,
                },
            }
            scand = tmp / "sampled-candidate.json"
            scand.write_text(json.dumps(c))
            q, t_ = tmp / "q.json", tmp / "t.json"
            w_q, _, _ = _run(
                ["check", str(scand), "--mode", "sampled", "--emit-queries", str(q), "--quiet"]
            )
            w_d, _, _ = _run(
                ["drive", str(q), "--candidate", str(scand), "-o", str(t_), "--substeps", "2"]
            )
            scert = tmp / "sampled.json"
            w_s, rss_s, _ = _run(
                [
                    "check",
                    str(scand),
                    "--mode",
                    "sampled",
                    "--transitions",
                    str(t_),
                    "-o",
                    str(scert),
                    "--quiet",
                ]
            )
            eps_s, verdict_s = _epsilon(scert)
            res.update(
                {
                    "epsilon_sampled": eps_s,
                    "verdict_sampled": verdict_s,
                    "sampled_seconds": {
                        "emit_queries": round(w_q, 2),
                        "drive": round(w_d, 2),
                        "check": round(w_s, 2),
                    },
                    "sampled_peak_rss_mb": round(rss_s, 1),
                    "sampled_constants": c["mode"]["sampled"],
                }
            )
    res["load_average_1min"] = round(os.getloadavg()[0], 2)
    res["machine"] = (
        f"{platform.machine()}, {os.cpu_count()} cpus, python {platform.python_version()}"
    )
    for k, v in res.items():
        print(f"{k:24s} {v}")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(res, indent=2) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
