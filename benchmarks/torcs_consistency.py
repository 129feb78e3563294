"""Consistency of the shipped TORCS estimates in the simulator, on fresh perturbed runs.

Records ``--runs`` perturbed runs (grid positions a quarter of the spacing off those of the
training and held-out runs, their own seed), then for each shipped sampled-mode certificate
of ``certificates/torcs/barrier`` (rechecked from its shipped transitions, which gives the
per-cell decisions): every recovery (the policy alone after a burst) that starts inside
{B ≥ 0} is followed, and each exit from {B ≥ 0} is matched to the grid cell it crosses
(:func:`abfcert.torcs.rowcheck.simulator_exits`). Writes
``benchmarks/results/torcs_consistency.json``.
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "certificates" / "torcs" / "barrier"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/torcs_consistency.json")
    args = ap.parse_args()

    from abfcert.learn.instance import TORCS
    from abfcert.learn.quickcheck import sampled_check
    from abfcert.torcs.barrier import RowConfig
    from abfcert.torcs.perturbed import record_perturbed
    from abfcert.torcs.policy import load
    from abfcert.torcs.rowcheck import simulator_exits

    load0 = os.getloadavg()[0]
    t = time.perf_counter()
    # the row's own perturbations (lane changes), from other grid positions and seeds
    cfg = replace(RowConfig().train, starts=args.runs, seed=args.seed, offset=0.25)
    rec = record_perturbed(load(ROOT / "certificates/torcs/policy.json"), cfg, say=lambda _: None)
    record_s = time.perf_counter() - t
    res: dict[str, object] = {
        "runs": args.runs,
        "seed": args.seed,
        "simulator_steps": rec.simulator_steps,
        "runs_lost": len(rec.left_track),
        "record_seconds": round(record_s, 1),
        "estimates": {},
    }
    estimates: dict[str, object] = {}
    for name, cand_name in (
        ("grid", "candidate.json"),
        ("local", "candidate.json"),
        ("state", "candidate.json"),
        ("reset", "reset.candidate.json"),
    ):
        data = (SHIPPED / cand_name).read_bytes()
        trans = (SHIPPED / f"{name}.transitions.json").read_bytes()
        cert = sampled_check(data, 1, answer=lambda _c, _q, trans=trans: _parse(trans))
        out = simulator_exits(json.loads(data), cert.result.cells.status, rec, TORCS)
        estimates[name] = out
        print(
            f"{name}: {out['started_inside']} of {out['recoveries']} recoveries start in B ≥ 0, "
            f"{out['exits']} exits, {out['exits_through_certified_cells']} through certified cells"
        )
    res["estimates"] = estimates
    res["load_average_1min"] = [load0, os.getloadavg()[0]]
    args.out.write_text(json.dumps(res, indent=1, allow_nan=False) + "\n")
    print(f"wrote {args.out}")


def _parse(data: bytes) -> object:
    from abfcert.schema.transitions import TransitionSet

    return TransitionSet.model_validate_json(data)


if __name__ == "__main__":
    main()
