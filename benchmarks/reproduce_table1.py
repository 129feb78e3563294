"""Table 1 of the paper, kinematic or dynamic row: our pipeline beside the paper's numbers.
``--system dynamic-5d`` is the row the paper retreated from (issue 13): the dynamic model's
barrier over all five states, certified in interval mode; ``--certificate`` reuses a check
already run (its decisions stand in for the leaves in the closed loop).

(``--system torcs``: the TORCS row on the real simulator, see ``benchmarks/table1_torcs.py``.)

Runs the barrier pipeline (kNN sampling, barrier training, adversarial rounds, final check) on
the shipped policy (``certificates/<system>/policy.json``; ``--train-policy`` retrains it),
at the paper's sizes (kinematic: N_s = N_u = 10,000, 742,500 cells; dynamic: N_s = N_u =
20,000, 22,500 cells over (d_e, θ_e)), then:

* the certified share in interval mode (sound) per orientation class, the verdict, the
  held-out safe rollout share inside {B ≥ 0} and the safe set's volume share;
* the sampled-mode ε of the same candidate (the paper's estimate; transitions from the
  built-in equations driver);
* closed-loop consistency: the continuous loop integrated from ≥ 200 states in {B ≥ 0} under
  worst-case and random curvature, every exit from {B ≥ 0} located and matched against the
  uncertified leaves.

For the dynamic row (partial observation) also: the sampled-mode and interval-mode certified
shares and verdicts of the same candidate, its hidden box H, whether H was proved invariant,
and the share of the recorded states near {B = 0} outside H; the closed loop then starts with
hidden states drawn from H.

``--candidate C`` skips training and measures an existing candidate (e.g. the shipped one).
Prints our row beside the paper's and writes ``benchmarks/results/table1_<system>.json``.
Timings depend on the machine's load, which is recorded (1-minute load average).
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
PAPERS = {
    "kinematic": {
        "N_s": 10000,
        "N_u": 10000,
        "grid_cells": 742500,
        "seconds_per_round": 61.50,
        "rounds": 50,
        "certified_percent": 99.05,
        "mode": "sampled (estimate)",
    },
    "dynamic": {
        "N_s": 20000,
        "N_u": 20000,
        "grid_cells": 22500,
        "seconds_per_round": 51.20,
        "rounds": 440,
        "certified_percent": 86.4,
        "mode": "sampled (estimate)",
    },
}
SAMPLED_CONSTANTS = {
    "dt": 0.01,
    "jacobian_step": 0.001,
    "accel_bound": 5.0,
    "second_order_bound": 10.0,
}


SYSTEMS = {"dynamic-5d": "dynamic5"}  # benchmark name → the learner's system


def _rel(path: Path) -> str:
    path = path.resolve()
    return str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path)


def _reuse(cert: Path, data: bytes) -> Any:
    """A certificate of the candidate, verified (signature, candidate hash), as the check's
    result would be: ``.predicate`` and no leaves (``.result`` None)."""
    from types import SimpleNamespace

    import abfcert

    report = abfcert.verify(cert, candidate=data)
    if not report.ok or report.predicate is None:
        failed = "; ".join(f"{f.name}: {f.detail}" for f in report.findings if not f.passed)
        raise SystemExit(f"{cert}: does not verify against the candidate: {failed}")
    return SimpleNamespace(predicate=report.predicate, result=None)


def _full_state(
    p: Any, final: Any, peak_rss_mb: float | None, workers: int, seconds: float
) -> dict[str, Any]:
    """Issue 13's extra keys: how the check scaled (base grid, leaves, boundary cells, time,
    memory)."""
    import resource

    rss = peak_rss_mb
    if rss is None and getattr(final, "result", None) is not None:
        # this process plus its largest worker, times the workers: an upper bound
        own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
        rss = own + child * max(1, workers)
    return {
        "base_grid": list(p.grid.cells),
        "leaves_examined": p.grid.leaves_examined,
        "boundary_cells": p.counts.boundary,
        "peak_rss_mb": None if rss is None else round(rss, 1),
        "check_seconds": seconds,
        "split": p.settings.split,
        "split_disturbances": p.settings.split_disturbances,
        "lie_bound": p.settings.lie_bound,
    }


def _load() -> float:
    return round(os.getloadavg()[0], 2)


def _sampled(data: bytes, workers: int, keep: list[Any] | None = None) -> dict[str, Any]:
    """The paper's sampled mode on a copy of the candidate (mode switched, same networks; a
    candidate that carries its own sampled constants keeps them)."""
    from abfcert.api import build_settings
    from abfcert.check.sampled import check_sampled, emit_queries
    from abfcert.drivers.equations import answer

    cand = json.loads(data)
    own = cand["mode"].get("sampled")
    constants = own if own is not None else SAMPLED_CONSTANTS
    if own is None:
        cand["mode"] = {"kind": "sampled", "sampled": SAMPLED_CONSTANTS}
        sdata = json.dumps(cand).encode()
    else:  # the candidate itself, byte for byte (its certificate names its hash)
        sdata = data
    t = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        q = Path(d) / "queries.json"
        emit_queries(sdata, q)
        trans = answer(sdata, q.read_bytes(), substeps=2)
        tdata = trans.model_dump_json().encode()
    res = check_sampled(sdata, tdata, build_settings(mode="sampled", workers=workers))
    if keep is not None:
        keep.append(res)
    p = res.predicate
    return {
        "epsilon_cells": p.epsilon.cells,
        "certified_percent": None if p.epsilon.cells is None else 100 * (1 - p.epsilon.cells),
        "epsilon_per_class": {c.dim: c.epsilon for c in p.epsilon.per_class},
        "verdict": f"{p.verdict.evidence} {p.verdict.klass}",
        "constants": constants,
        "seconds": round(time.perf_counter() - t, 1),
        "cells_without_data": None if p.sampled is None else p.sampled.cells_without_data,
        "constant_checks": []
        if p.sampled is None
        else [c.model_dump(mode="json") for c in p.sampled.constant_checks],
    }


def _consistency(
    cand: dict[str, Any],
    result: Any,
    n: int,
    system: str = "kinematic",
    leaks: Any = None,
    starts: str = "drawn",
) -> dict[str, Any]:
    from abfcert.learn.consistency import check_consistency
    from abfcert.learn.instance import INSTANCES

    out = {}
    for mode in ("worst", "random"):
        t = time.perf_counter()
        c = check_consistency(
            cand,
            result,
            INSTANCES[system],
            n=n,
            duration=5.0,
            dt=0.005,
            mode=mode,
            leaks=leaks,
            starts=starts,
        )
        s = c.summary()
        s["seconds"] = round(time.perf_counter() - t, 1)
        out[mode] = s
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--system", choices=["kinematic", "dynamic", "dynamic-5d", "torcs"], default="kinematic"
    )
    ap.add_argument("--policy", type=Path, default=None, help="[certificates/<system>/policy.json]")
    ap.add_argument("--train-policy", action="store_true", help="retrain the SAC policy first")
    ap.add_argument(
        "--candidate", type=Path, default=None, help="measure this candidate (no training)"
    )
    ap.add_argument(
        "--certificate",
        type=Path,
        default=None,
        help="with --candidate: this certificate of it instead of a new check",
    )
    ap.add_argument(
        "--peak-rss-mb",
        type=float,
        default=None,
        help="with --certificate: the measured peak memory of the check that wrote it",
    )
    ap.add_argument(
        "--check-seconds",
        type=float,
        default=None,
        help="with --certificate made under SOURCE_DATE_EPOCH (which leaves the timings out of "
        "it): the measured wall time of the check that wrote it",
    )
    ap.add_argument("--run-dir", type=Path, default=None, help="[runs/table1-<system>]")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=None)
    ap.add_argument("--skip-sampled", action="store_true")
    ap.add_argument("--trajectories", type=int, default=200)
    ap.add_argument(
        "--write-candidate", type=Path, default=None, help="also write the trained candidate here"
    )
    ap.add_argument(
        "--out", type=Path, default=None, help="[benchmarks/results/table1_<system>.json]"
    )
    ap.add_argument(
        "--loop-mode",
        choices=["grid", "local"],
        default="local",
        help="torcs: how the loop's sampled checks are answered from the recorded data",
    )
    ap.add_argument("--skip-state", action="store_true", help="torcs: no state-reset estimate")
    ap.add_argument(
        "--reset-loop", action="store_true", help="torcs: also the loop with state resets"
    )
    ap.add_argument("--write-reset-candidate", type=Path, default=None, help="torcs: its candidate")
    ap.add_argument(
        "--transitions-dir", type=Path, default=None, help="torcs: keep each estimate's answers"
    )
    args = ap.parse_args()
    if args.system == "torcs":
        _torcs(args)
        return
    if args.certificate is not None and args.candidate is None:
        ap.error("--certificate needs --candidate")
    if args.check_seconds is not None and args.certificate is None:
        ap.error("--check-seconds needs --certificate")
    system = SYSTEMS.get(args.system, args.system)
    policy_row = "kinematic" if system == "kinematic" else "dynamic"  # dynamic-5d: the same policy
    args.policy = args.policy or ROOT / "certificates" / policy_row / "policy.json"
    args.run_dir = args.run_dir or ROOT / "runs" / f"table1-{args.system}"
    args.out = args.out or RESULTS / f"table1_{args.system.replace('-', '_')}.json"

    import abfcert
    from abfcert.api import build_settings
    from abfcert.learn import presets
    from abfcert.learn.adversarial import run_barrier
    from abfcert.learn.policy import load_policy, save_policy, train_policy
    from abfcert.learn.runfolder import RunFolder

    res: dict[str, Any] = {"system": args.system, "load_average_1min_start": _load()}
    leaks = None
    stages: dict[str, float] = {}
    pre = presets.full(args.seed, args.workers, system)
    final_sampled = None
    if args.candidate is None:
        if args.train_policy:
            t = time.perf_counter()
            pcfg = presets.full(presets.POLICY_SEED[system], 1, system).policy
            block, log = train_policy(pcfg, pre.instance)
            save_policy(
                args.policy,
                block,
                log,
                f"benchmarks/reproduce_table1.py --system {system} --train-policy",
            )
            stages["policy"] = round(time.perf_counter() - t, 1)
            res["policy"] = {"trained": True, "path": str(args.policy)}
        else:
            block = load_policy(args.policy)
            res["policy"] = {
                "trained": False,
                "reused": str(
                    args.policy.relative_to(ROOT)
                    if args.policy.is_relative_to(ROOT)
                    else args.policy
                ),
            }
        cfg = pre.barrier if args.rounds is None else replace(pre.barrier, max_rounds=args.rounds)
        run = RunFolder(args.run_dir)
        for f in run.path.glob("*"):
            f.unlink()
        t = time.perf_counter()
        kw = {} if system == "kinematic" else {"name": f"{system}-sac-barrier"}
        br = run_barrier(
            cfg,
            block,
            run,
            instance=pre.instance,
            command=f"benchmarks/reproduce_table1.py --system {system}",
            **kw,
        )
        pipeline = time.perf_counter() - t
        stages.update(br.stage_seconds)
        data, cand, final, final_sampled = br.data, br.candidate, br.final, br.final_sampled
        if args.write_candidate:
            args.write_candidate.write_bytes(data)
        rounds = [e for e in br.rounds if e["round"] >= 1]
        res.update(
            {
                "rounds": len(rounds),
                "best_round": br.best_round,
                "seconds_per_round": round(
                    sum(e["wall_seconds"] for e in rounds) / max(1, len(rounds)), 2
                ),
                "first_training_seconds": stages.get("first_training"),
                "barrier_pipeline_seconds": round(pipeline, 1),
                "round_log": [
                    {
                        k: e[k]
                        for k in (
                            "round",
                            "wall_seconds",
                            "train_seconds",
                            "check_seconds",
                            "epsilon",
                            "verdict_value",
                            "uncertified",
                            "boundary",
                            "sign_failures",
                        )
                    }
                    for e in br.rounds
                ],
                "prepare": br.prepare_stats,
            }
        )
        # the counts actually drawn (rollout states, kNN states), anchors reported apart
        n_s, n_u = br.prepare_stats["n_safe_rollout_states"], br.prepare_stats["n_unsafe_knn"]
    else:
        data = args.candidate.read_bytes()
        cand = json.loads(data)
        t = time.perf_counter()
        if args.certificate is None:
            final = abfcert.check(data, settings=build_settings(workers=args.workers))
            stages["final_check"] = round(time.perf_counter() - t, 1)
        else:
            final = _reuse(args.certificate, data)
            recorded = final.predicate.timings.wall_seconds
            if args.check_seconds is not None and recorded:
                ap.error(f"--check-seconds: {args.certificate} records its own ({recorded} s)")
            stages["final_check"] = recorded if args.check_seconds is None else args.check_seconds
            res["certificate"] = _rel(args.certificate)
            from abfcert.learn.consistency import Leaks

            leaks = Leaks.from_certificate(final.predicate)
        res["candidate"] = _rel(args.candidate)
        n_s, n_u = pre.barrier.safe.n_safe, pre.barrier.n_unsafe
    p = final.predicate
    # the certificate's own timings, or (made under SOURCE_DATE_EPOCH) the measured ones
    wall = p.timings.wall_seconds if args.check_seconds is None else args.check_seconds
    eps = p.epsilon.cells
    sep = p.separation
    res.update(
        {
            "N_s": n_s,
            "N_u": n_u,
            "grid_cells": p.grid.total,
            "mode": p.settings.mode,
            "depth": p.settings.depth,
            "certified_percent": None if eps is None else round(100 * (1 - eps), 4),
            "epsilon_cells": eps,
            "epsilon_per_class": {c.dim: c.epsilon for c in p.epsilon.per_class},
            "certified_percent_per_class": {
                c.dim: None if c.epsilon is None else round(100 * (1 - c.epsilon), 4)
                for c in p.epsilon.per_class
            },
            "epsilon_verdict_value": p.epsilon.verdict_value,
            "epsilon_area_estimate": p.epsilon.area_estimate,
            "verdict": f"{p.verdict.evidence} {p.verdict.klass}",
            "counts": p.counts.model_dump(),
            "separation_proved": sep.proved,
            "enclosure_proved": p.enclosure.proved,
            "safe_holdout_inside_percent": None
            if sep.safe_holdout_inside.share is None
            else round(100 * sep.safe_holdout_inside.share, 3),
            "safe_holdout_states": sep.safe_holdout_inside.count,
            "safe_set_volume_share": sep.volume_share_estimate,
            "safe_set_volume_share_bounds": [sep.volume_share_lower, sep.volume_share_upper],
            "leaking_regions": p.regions_total,
            "final_check_wall_seconds": wall,
            "final_check_stages": p.timings.stages,
        }
    )
    if args.check_seconds is not None:
        res["final_check_wall_seconds_source"] = "measured outside the check (--check-seconds)"
    if not pre.instance.hidden and system != "kinematic":
        res |= _full_state(p, final, args.peak_rss_mb, args.workers, wall)
    sampled_results: list[Any] = []
    if not args.skip_sampled:
        t = time.perf_counter()
        res["sampled"] = _sampled(data, args.workers, sampled_results)
        stages["sampled_check"] = round(time.perf_counter() - t, 1)
    if pre.instance.hidden:
        res |= _partial_observation(pre.instance, cand, p, res.get("sampled"))
    t = time.perf_counter()
    res["closed_loop"] = _consistency(cand, final.result, args.trajectories, system, leaks)
    if pre.instance.hidden and sampled_results:
        # the same starts against the sampled estimate's cells: an exit through a cell the
        # estimate calls certified shows where the estimate is wrong
        res["closed_loop_vs_sampled"] = _consistency(
            cand, sampled_results[0], args.trajectories, system
        )
        # starts at recorded full states (hidden states the loop produced, not drawn from H):
        # what the estimate's premise, the nearest recorded hidden state, speaks about
        res["closed_loop_recorded_starts_vs_sampled"] = _consistency(
            cand, sampled_results[0], args.trajectories, system, starts="recorded"
        )
    stages["closed_loop"] = round(time.perf_counter() - t, 1)
    _ = final_sampled
    res["stage_seconds"] = stages
    res["total_seconds"] = round(
        sum(v for k, v in stages.items() if k not in ("sampled_check", "closed_loop")), 1
    )
    res["load_average_1min_end"] = _load()
    res["machine"] = (
        f"{platform.machine()}, {os.cpu_count()} cpus, python {platform.python_version()}"
    )
    res["paper"] = PAPERS["dynamic" if system == "dynamic5" else system]
    _print(res)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(res, indent=1, allow_nan=False) + "\n")
    print(f"wrote {args.out}")


def _torcs(args: argparse.Namespace) -> None:
    """The TORCS row (``benchmarks/table1_torcs.py``)."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import table1_torcs

    args.policy = args.policy or ROOT / "certificates" / "torcs" / "policy.json"
    args.run_dir = args.run_dir or ROOT / "runs" / "table1-torcs"
    args.out = args.out or RESULTS / "table1_torcs.json"
    res = table1_torcs.run(args, ROOT)
    table1_torcs.show(res)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(res, indent=1, allow_nan=False) + "\n")
    print(f"wrote {args.out}")


def _partial_observation(
    instance: Any, cand: dict[str, Any], p: Any, sampled: dict[str, Any] | None
) -> dict[str, Any]:
    """The dynamic row's extra keys: both modes side by side, the hidden box and its proof,
    and the share of the recorded states near {B = 0} outside H (recomputed from the
    candidate's recorded states and barrier, as the learner chose H)."""
    import numpy as np

    from abfcert.learn.hiddenbox import HiddenBoxConfig, near_zero_level, outside

    h = p.hidden
    full = np.array(cand["samples"]["full_states"]["points"])
    near = near_zero_level(instance, cand["barrier"], full, HiddenBoxConfig().band)
    cols = list(instance.hidden_columns)
    lo, hi = np.array(cand["hidden"]["lo"]), np.array(cand["hidden"]["hi"])
    eps = p.epsilon.cells
    return {
        "certified_percent_interval": None if eps is None else round(100 * (1 - eps), 4),
        "verdict_interval": f"{p.verdict.evidence} {p.verdict.klass}",
        "certified_percent_sampled": None if sampled is None else sampled["certified_percent"],
        "verdict_sampled": None if sampled is None else sampled["verdict"],
        "hidden_box": {"dims": list(h.dims), "lo": list(lo), "hi": list(hi)},
        "hidden_invariance": {
            "proved": h.proved,
            "faces_checked": h.faces_checked,
            "failed": h.failed,
            "assumption": h.assumption,
        },
        "hidden_outside_share": float(outside(near[:, cols], lo, hi).mean())
        if near.shape[0]
        else None,
        "hidden_recorded_near_zero_level": int(near.shape[0]),
        "hidden_outside_share_all_recorded": h.recorded_outside_share,
    }


def _print(r: dict[str, Any]) -> None:
    def f(x: Any, fmt: str = "{}") -> str:
        return "–" if x is None else fmt.format(x)

    paper = PAPERS["dynamic" if r["system"] == "dynamic-5d" else r["system"]]

    rows = [
        ("N_s", paper["N_s"], r["N_s"]),
        ("N_u", paper["N_u"], r["N_u"]),
        ("# of grid cells", paper["grid_cells"], r["grid_cells"]),
        ("time per training round (s)", paper["seconds_per_round"], r.get("seconds_per_round")),
        ("# of retraining rounds", paper["rounds"], r.get("rounds")),
        ("certified % (1 − ε)", paper["certified_percent"], r["certified_percent"]),
        ("mode", paper["mode"], f"{r['mode']} (sound), depth {r['depth']}"),
    ]
    print(f"{r['system'].capitalize():32s} {'paper':>22s} {'abfcert':>28s}")
    for name, a, b in rows:
        print(f"{name:32s} {f(a):>22s} {f(b):>28s}")
    print(
        f"{'per class certified %':32s} {'':>22s} {json.dumps(r['certified_percent_per_class']):>28s}"
    )
    print(f"{'verdict':32s} {'':>22s} {r['verdict']:>28s}")
    if "base_grid" in r:
        print(
            f"base grid {r['base_grid']}, {r['boundary_cells']} boundary cells, "
            f"{r['leaves_examined']} leaves ({r['split']} split), check {r['check_seconds']} s, "
            f"peak RSS {f(r['peak_rss_mb'])} MB"
        )
    if "sampled" in r:
        s = r["sampled"]
        print(
            f"{'sampled-mode certified %':32s} {'':>22s} {f(s['certified_percent'], '{:.3f}'):>28s}"
        )
    if "hidden_box" in r:
        hb = r["hidden_box"]
        box = ", ".join(
            f"{d} [{a:.3g}, {b:.3g}]"
            for d, a, b in zip(hb["dims"], hb["lo"], hb["hi"], strict=True)
        )
        print(
            f"{'interval-mode certified %':32s} {'':>22s} {f(r['certified_percent_interval']):>28s}"
        )
        print(
            f"{'verdict (interval, sampled)':32s} {'':>22s} {r['verdict_interval'] + ', ' + str(r['verdict_sampled']):>28s}"
        )
        print(f"hidden box H: {box}; invariance proved: {r['hidden_invariance']['proved']}")
        share = r["hidden_outside_share"]
        print(
            f"recorded states near B = 0 outside H: {f(share if share is None else 100 * share, '{:.2f}')} %"
        )
    print(
        f"{'held-out safe states in B ≥ 0 %':32s} {'':>22s} {f(r['safe_holdout_inside_percent']):>28s}"
    )
    print(f"{'volume share of B ≥ 0':32s} {'':>22s} {f(r['safe_set_volume_share'], '{:.4f}'):>28s}")
    for key, what in (
        ("closed_loop", "interval"),
        ("closed_loop_vs_sampled", "sampled"),
        ("closed_loop_recorded_starts_vs_sampled", "sampled, recorded starts"),
    ):
        for mode, c in r.get(key, {}).items():
            print(
                f"closed loop ({mode} κ, against the {what} cells): {c['trajectories']} trajectories, "
                f"{c['exits']} exits, {c['exits_through_uncertified_leaves']} through uncertified leaves"
            )
    print(
        f"stage seconds: {json.dumps(r['stage_seconds'])}; total {r['total_seconds']} s; "
        f"load {r['load_average_1min_start']} → {r['load_average_1min_end']}"
    )


if __name__ == "__main__":
    main()
