"""Table 1, TORCS row (``reproduce_table1.py --system torcs``): our pipeline on real TORCS.

Records perturbed grid runs (:mod:`abfcert.torcs.perturbed`), runs the barrier loop with
TORCS as its transition source (:mod:`abfcert.torcs.barrier`; the sampled-mode loop answered
from the recorded data, ``--loop-mode``), then estimates the kept candidate three ways:

* ``grid``: every query answered by the nearest recorded transition (the paper's setting);
* ``local``: an affine fit of the nearest recorded transitions (still no reset);
* ``state``: TORCS placed at every query (beyond the paper: arbitrary resets);

and measures, in the simulator, the held-out recoveries that start inside {B ≥ 0}: how many
leave it and through which cells. Writes ``benchmarks/results/table1_torcs.json`` with the
kinematic row's keys (those that exist for a black box) plus the TORCS keys.
"""

from __future__ import annotations

import json
import os
import platform
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

PAPER = {
    "N_s": 20000,
    "N_u": 20000,
    "grid_cells": 22500,
    "seconds_per_round": 45.0,
    "rounds": 587,
    "certified_percent": 91.14,
    "mode": "sampled (estimate)",
    "total_hours": 7.3,
}


def _pct(eps: float | None) -> float | None:
    return None if eps is None else round(100.0 * (1.0 - eps), 4)


def _estimate(src: Any, data: bytes, mode: str, keep: Path | None) -> tuple[dict[str, Any], Any]:
    from abfcert.learn.quickcheck import sampled_check
    from abfcert.torcs.rowcheck import query_distances

    src.row = replace(src.row, mode=mode)
    t = time.perf_counter()
    cert = sampled_check(data, 1, answer=src.answer, keep_transitions=keep)
    seconds = time.perf_counter() - t
    tdata = src.answered[-1].model_dump_json().encode()
    dist = query_distances(data, tdata)
    p = cert.predicate
    return {
        "certified_percent": _pct(p.epsilon.cells),
        "certified_percent_worst_class": _pct(p.epsilon.verdict_value),
        "certified_percent_per_class": {c.dim: _pct(c.epsilon) for c in p.epsilon.per_class},
        "verdict": f"{p.verdict.evidence} {p.verdict.klass}",
        "counts": p.counts.model_dump(),
        "queries": len(src.answered[-1].state),
        "cells_without_data": p.sampled.cells_without_data,
        "median_query_distance": float(np.median(dist)) if dist.size else None,
        "max_query_distance": float(dist.max()) if dist.size else None,
        "constant_checks": [c.model_dump(mode="json") for c in p.sampled.constant_checks],
        "seconds": round(seconds, 1),
    }, cert


def _rounds(
    log: list[dict[str, Any]], best: int, stages: dict[str, float], prepare: dict[str, Any]
) -> dict[str, Any]:
    rounds = [e for e in log if e["round"] >= 1]
    keys = (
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
    return {
        "rounds": len(rounds),
        "best_round": best,
        "seconds_per_round": round(sum(e["wall_seconds"] for e in rounds) / max(1, len(rounds)), 2),
        "max_seconds_per_round": max((e["wall_seconds"] for e in rounds), default=None),
        "first_training_seconds": stages.get(
            "first_training", log[0]["train_seconds"] if log else None
        ),
        "round_log": [{k: e[k] for k in keys} for e in log],
        "prepare": prepare,
    }


def run(args: Any, root: Path) -> dict[str, Any]:
    import torch

    from abfcert.learn.presets import torcs_barrier
    from abfcert.torcs import perturbed
    from abfcert.torcs.barrier import RowConfig, TorcsSource, at_step, run_row, torcs_instance
    from abfcert.torcs.rowcheck import simulator_exits

    torch.set_num_threads(1)
    res: dict[str, Any] = {"system": "torcs", "load_average_1min_start": os.getloadavg()[0]}
    block = json.loads(args.policy.read_text())
    row = RowConfig(mode=args.loop_mode)
    cfg = torcs_barrier(args.seed)
    if args.rounds is not None:
        cfg = replace(cfg, max_rounds=args.rounds)
    stages: dict[str, float] = {}
    t0 = time.perf_counter()
    if args.candidate is None:
        out = run_row(
            block,
            cfg,
            row,
            args.run_dir,
            command="benchmarks/reproduce_table1.py --system torcs",
        )
        br, src, inst = out.run, out.source, out.instance
        data = br.data
        stages |= {"record": out.seconds["record"], **br.stage_seconds}
        res |= _rounds(br.rounds, br.best_round, br.stage_seconds, br.prepare_stats)
        n_s, n_u = br.prepare_stats["n_safe_recorded"], br.prepare_stats["n_unsafe_knn"]
    else:
        data = args.candidate.read_bytes()
        rec = at_step(perturbed.load(str(args.run_dir / "torcs-train.npz")), row)
        hold = at_step(perturbed.load(str(args.run_dir / "torcs-train-holdout.npz")), row)
        inst = torcs_instance(rec, row)
        src = TorcsSource(inst, rec, hold, row, block)
        from abfcert.learn.runfolder import RunFolder

        folder = RunFolder(args.run_dir)
        cfg_doc = folder.read_json("config.json")
        best = folder.read_json("best.json")["round"]
        res |= _rounds(folder.rounds(), best, {}, cfg_doc["prepare"])
        n_s, n_u = cfg_doc["prepare"]["n_safe_recorded"], cfg_doc["prepare"]["n_unsafe_knn"]
        res["candidate"] = str(args.candidate)
    res["barrier_pipeline_seconds"] = round(time.perf_counter() - t0, 1)
    cand = json.loads(data)
    if args.write_candidate:
        args.write_candidate.write_bytes(data)
    estimates: dict[str, dict[str, Any]] = {}
    certs: dict[str, Any] = {}
    modes = ("grid", "local") if args.skip_state else ("grid", "local", "state")
    for mode in modes:
        keep = (
            None
            if args.transitions_dir is None
            else args.transitions_dir / f"{mode}.transitions.json"
        )
        t = time.perf_counter()
        estimates[mode], certs[mode] = _estimate(src, data, mode, keep)
        stages[f"estimate_{mode}"] = round(time.perf_counter() - t, 1)
        print(
            f"{mode}: {json.dumps({k: estimates[mode][k] for k in ('certified_percent', 'queries', 'median_query_distance')})}"
        )
    main = certs[args.loop_mode].predicate
    sep = main.separation
    state_steps = estimates.get("state", {}).get("queries", 0)
    res |= {
        "N_s": n_s,
        "N_u": n_u,
        "grid_cells": main.grid.total,
        "mode": "sampled",
        "depth": 0,
        "loop_mode": args.loop_mode,
        "certified_percent": estimates[args.loop_mode]["certified_percent"],
        "epsilon_cells": main.epsilon.cells,
        "epsilon_per_class": {c.dim: c.epsilon for c in main.epsilon.per_class},
        "certified_percent_per_class": estimates[args.loop_mode]["certified_percent_per_class"],
        "epsilon_verdict_value": main.epsilon.verdict_value,
        "epsilon_area_estimate": main.epsilon.area_estimate,
        "verdict": estimates[args.loop_mode]["verdict"],
        "counts": main.counts.model_dump(),
        "separation_proved": sep.proved,
        "enclosure_proved": main.enclosure.proved,
        "safe_holdout_inside_percent": None
        if sep.safe_holdout_inside.share is None
        else round(100 * sep.safe_holdout_inside.share, 3),
        "safe_holdout_states": sep.safe_holdout_inside.count,
        "safe_set_volume_share": sep.volume_share_estimate,
        "safe_set_volume_share_bounds": [sep.volume_share_lower, sep.volume_share_upper],
        "sampled": estimates,
        "certified_percent_grid_reset": estimates["grid"]["certified_percent"],
        "certified_percent_local": estimates["local"]["certified_percent"],
        "certified_percent_state_reset": estimates.get("state", {}).get("certified_percent"),
        "median_query_distance": estimates["grid"]["median_query_distance"],
        "median_query_distance_state_reset": estimates.get("state", {}).get(
            "median_query_distance"
        ),
        "transitions": int(src.x0.shape[0]),
        "simulator_steps": int(src.rec.simulator_steps + src.holdout.simulator_steps + state_steps),
        "hidden_box": cand.get("hidden"),
        "initial_box": cand["initial"][0],
    }
    t = time.perf_counter()
    res["closed_loop"] = {
        mode: simulator_exits(cand, certs[mode].result.cells.status, src.holdout, inst)
        for mode in certs
    }
    stages["closed_loop"] = round(time.perf_counter() - t, 1)
    if args.reset_loop:
        t = time.perf_counter()
        res["state_reset_loop"] = _reset_loop(args, block, cfg, row, src)
        stages["state_reset_loop"] = round(time.perf_counter() - t, 1)
    res["stage_seconds"] = stages
    res["total_seconds"] = round(time.perf_counter() - t0, 1)
    res["load_average_1min_end"] = os.getloadavg()[0]
    res["machine"] = (
        f"{platform.machine()}, {os.cpu_count()} cpus, python {platform.python_version()}"
    )
    res["paper"] = PAPER
    return res


def _reset_loop(args: Any, block: dict[str, Any], cfg: Any, row: Any, src: Any) -> dict[str, Any]:
    """Beyond the paper: the same loop on the same recordings with every check's queries and
    every counterexample's successor answered by placing TORCS at the state."""
    from abfcert.torcs.barrier import run_row
    from abfcert.torcs.rowcheck import query_distances, simulator_exits

    keep = None if args.transitions_dir is None else args.transitions_dir / "reset.transitions.json"
    out = run_row(
        block,
        cfg,
        replace(row, mode="state", successor_mode="state"),
        args.run_dir / "state-reset-loop",
        data=args.run_dir / "torcs-train.npz",
        keep_transitions=keep,
        command="benchmarks/reproduce_table1.py --system torcs --reset-loop",
    )
    br = out.run
    if args.write_reset_candidate:
        args.write_reset_candidate.write_bytes(br.data)
    p = br.final_sampled.predicate
    dist = query_distances(br.data, out.source.answered[-1].model_dump_json().encode())
    return {
        **_rounds(br.rounds, br.best_round, br.stage_seconds, br.prepare_stats),
        "certified_percent": _pct(p.epsilon.cells),
        "certified_percent_worst_class": _pct(p.epsilon.verdict_value),
        "certified_percent_per_class": {c.dim: _pct(c.epsilon) for c in p.epsilon.per_class},
        "verdict": f"{p.verdict.evidence} {p.verdict.klass}",
        "counts": p.counts.model_dump(),
        "queries": len(out.source.answered[-1].state),
        "median_query_distance": float(np.median(dist)) if dist.size else None,
        "constant_checks": [c.model_dump(mode="json") for c in p.sampled.constant_checks],
        "safe_holdout_inside_percent": None
        if p.separation.safe_holdout_inside.share is None
        else round(100 * p.separation.safe_holdout_inside.share, 3),
        "closed_loop": simulator_exits(
            br.candidate, br.final_sampled.result.cells.status, src.holdout, out.instance
        ),
        "stage_seconds": br.stage_seconds,
    }


def show(r: dict[str, Any]) -> None:
    rows = [
        ("N_s", PAPER["N_s"], r["N_s"]),
        ("N_u", PAPER["N_u"], r["N_u"]),
        ("# of grid cells", PAPER["grid_cells"], r["grid_cells"]),
        ("time per training round (s)", PAPER["seconds_per_round"], r.get("seconds_per_round")),
        ("# of retraining rounds", PAPER["rounds"], r.get("rounds")),
        ("certified %, grid resets", PAPER["certified_percent"], r["certified_percent_grid_reset"]),
        ("certified %, local fits", "–", r["certified_percent_local"]),
        ("certified %, state resets", "–", r["certified_percent_state_reset"]),
        ("held-out states in B ≥ 0 %", "–", r["safe_holdout_inside_percent"]),
        ("total (s)", PAPER["total_hours"] * 3600, r["total_seconds"]),
    ]
    print(f"{'TORCS':32s} {'paper':>14s} {'abfcert':>14s}")
    for name, a, b in rows:
        print(f"{name:32s} {a!s:>14s} {b!s:>14s}")
    if "state_reset_loop" in r:
        s = r["state_reset_loop"]
        print(
            f"{'state-reset loop: certified %':32s} {'–':>14s} {s['certified_percent']!s:>14s} "
            f"(worst class {s['certified_percent_worst_class']}, {s['rounds']} rounds, {s['seconds_per_round']} s each)"
        )
    for mode, c in r["closed_loop"].items():
        print(
            f"simulator recoveries ({mode} cells): {c['started_inside']} start in B ≥ 0, "
            f"{c['exits']} exits, {c['exits_through_certified_cells']} through certified cells"
        )
