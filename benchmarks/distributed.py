"""Dask distributed against the process pool: the same payload, and what the engine costs.

Checks one candidate on four engines — the process pool with 1 and 2 workers, a Dask
LocalCluster with 1 and 2 single-threaded worker processes — and reports for each the wall
time of the check (the cluster is started beforehand; its start-up is reported apart), the
decisions digest, and whether the whole payload (less the issue time and the timings) is
byte-identical to the 1-worker pool's. The engine's overhead per task is measured two ways:
from the real check, (Dask wall − pool wall) / tasks at equal worker counts (which includes
each Dask worker compiling the candidate at its first task, where the 1-worker pool reuses the
caller's compiled problem), and directly, as the wall time per task of a map of no-op tasks
through each engine's runner after a warm-up.

The candidate is ``certificates/kinematic/candidate.json`` (742,500 cells) by default, or
with ``--synthetic`` the seeded stand-in of ``benchmarks/synthetic.py`` at ``--cells``. Run it
as ``nice -n 5 python benchmarks/distributed.py``; it prints a table and writes
benchmarks/results/distributed.json.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

# run as a script, this file's folder comes first on sys.path, and this file's name would
# shadow the `distributed` package: drop the folder (synthetic.py is loaded by its path)
HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != HERE]

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one BLAS thread per process, as the CLI

import platform  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from typing import Any  # noqa: E402

from abfcert.attest import canonicalize  # noqa: E402
from abfcert.check.cluster import open_engine  # noqa: E402
from abfcert.check.pool import Compiled, Engine, PoolRunner, auto_chunk  # noqa: E402
from abfcert.check.run import check_candidate  # noqa: E402
from abfcert.check.settings import Settings  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "distributed.json"
NOOP_TASKS = 400


def _candidate(synthetic: bool, cells: list[int]) -> tuple[bytes, str]:
    if not synthetic:
        return (ROOT / "certificates/kinematic/candidate.json").read_bytes(), (
            "certificates/kinematic/candidate.json"
        )
    import importlib.util

    spec = importlib.util.spec_from_file_location("synthetic", HERE / "synthetic.py")
    assert spec is not None and spec.loader is not None
    synthetic = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(synthetic)
    return synthetic.build(cells=tuple(cells)), f"benchmarks/synthetic.py (seed 0, {cells})"


def _payload(statement: dict[str, Any]) -> bytes:
    st = json.loads(json.dumps(statement))
    st["predicate"].pop("issued_at")
    st["predicate"].pop("timings")
    return canonicalize(st)


def noop(c: Compiled, task: tuple[int, int]) -> tuple[int, int]:
    """A task that does nothing: what is left of its wall time is the engine's."""
    return task


def _per_task(engine: Engine, data: bytes, s: Settings) -> float:
    """Seconds per no-op task mapped through a fresh runner of ``engine`` (after one warm-up
    map, so that neither the pool's start nor a worker's first compile is counted)."""
    from abfcert.check.pool import compile_state

    runner = engine(data, compile_state(data, s))
    try:
        tasks = [(i, i + 1) for i in range(NOOP_TASKS)]
        runner.map(noop, tasks[: 2 * max(1, s.workers)])
        t = time.perf_counter()
        runner.map(noop, tasks)
        return (time.perf_counter() - t) / NOOP_TASKS
    finally:
        runner.close()


def _run(
    label: str, data: bytes, s: Settings, engine: Engine, repeat: int, per_task: float
) -> dict[str, Any]:
    walls, payloads = [], []
    res = None
    for _ in range(repeat):
        t = time.perf_counter()
        res = check_candidate(data, s, engine=engine)
        walls.append(time.perf_counter() - t)
        payloads.append(_payload(res.statement))
    assert res is not None
    pred = res.predicate
    return {
        "engine": label,
        "wall_seconds": round(min(walls), 3),
        "wall_seconds_all": [round(w, 3) for w in walls],
        "decisions_sha256": pred.digests.decisions_sha256,
        "verdict": pred.verdict.summary or f"{pred.verdict.evidence} {pred.verdict.klass}",
        "open_cells": res.cells.opened,
        "phase2_tasks": _groups(res.cells.opened, res.cells.budget),
        "noop_seconds_per_task": round(per_task, 6),
        "_payload": payloads,
    }


def _groups(opened: int, budget: int) -> int:
    """The refinement tasks of ``opened`` open cells at a leaf budget ``budget``."""
    from abfcert.check.bisect import LEAVES_IN_MEMORY

    return -(-opened // max(1, LEAVES_IN_MEMORY // max(1, budget))) if opened else 0


def _table(rows: list[dict[str, Any]], print_: Callable[[str], None]) -> None:
    head = f"{'engine':24s} {'wall s':>8s} {'no-op ms/task':>14s} {'identical':>9s}  decisions"
    print_(head)
    for r in rows:
        print_(
            f"{r['engine']:24s} {r['wall_seconds']:8.2f} {1e3 * r['noop_seconds_per_task']:14.3f} "
            f"{'yes' if r['identical'] else 'NO':>9s}  {r['decisions_sha256'][:16]}…"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--synthetic", action="store_true", help="the synthetic stand-in candidate")
    ap.add_argument("--cells", type=int, nargs=3, default=[60, 60, 17])
    ap.add_argument("--repeat", type=int, default=2, help="checks per engine (the best counts)")
    ap.add_argument("--chunk-size", type=int, default=0, help="cells per task [automatic]")
    args = ap.parse_args()
    data, source = _candidate(args.synthetic, args.cells)

    rows: list[dict[str, Any]] = []
    startup: dict[str, float] = {}
    for n in (1, 2):
        s = Settings(workers=n, chunk_size=args.chunk_size)
        rows.append(
            _run(
                f"process pool, {n}",
                data,
                s,
                PoolRunner,
                args.repeat,
                _per_task(PoolRunner, data, s),
            )
        )
    for n in (1, 2):
        s = Settings(workers=n, chunk_size=args.chunk_size)
        t = time.perf_counter()
        with open_engine(local=n) as engine:
            startup[f"LocalCluster, {n}"] = round(time.perf_counter() - t, 3)
            per_task = _per_task(engine, data, s)
            rows.append(_run(f"Dask LocalCluster, {n}", data, s, engine, args.repeat, per_task))

    ref = rows[0]["_payload"][0]
    for r in rows:
        r["identical"] = all(p == ref for p in r.pop("_payload"))
    from abfcert.check.grid import Grid
    from abfcert.schema import load_candidate

    cand = load_candidate(data)
    grid = Grid.build(cand.domain.lo, cand.domain.hi, cand.grid.cells)
    chunk = args.chunk_size or auto_chunk(grid)
    phase1 = -(-grid.n_cells // chunk)
    tasks = phase1 + rows[0]["phase2_tasks"]
    overhead = {
        f"{n} worker{'s' if n > 1 else ''}": round(
            (rows[2 + i]["wall_seconds"] - rows[i]["wall_seconds"]) / tasks, 4
        )
        for i, n in enumerate((1, 2))
    }
    _table(rows, print)
    print(
        f"cluster start-up s: {startup}; tasks: {phase1} chunks of {chunk:,} cells, "
        f"{rows[0]['phase2_tasks']} refinement groups ({rows[0]['open_cells']:,} open cells)"
    )
    print(f"overhead per task from the check, (Dask − pool) / tasks, s: {overhead}")
    res = {
        "candidate": source,
        "cells": grid.n_cells,
        "chunk_cells": chunk,
        "phase1_tasks": phase1,
        "phase2_tasks": rows[0]["phase2_tasks"],
        "open_cells": rows[0]["open_cells"],
        "runs": rows,
        "all_identical": all(r["identical"] for r in rows),
        "decisions_identical": len({r["decisions_sha256"] for r in rows}) == 1,
        "overhead_seconds_per_task_from_check": overhead,
        "cluster_startup_seconds": startup,
        "repeat": args.repeat,
        "load_average_1min": round(os.getloadavg()[0], 2),
        "machine": f"{platform.machine()}, {os.cpu_count()} cpus, python {platform.python_version()}",
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    name = OUT if not args.synthetic else OUT.with_name("distributed_synthetic.json")
    name.write_text(json.dumps(res, indent=2) + "\n")
    print(f"wrote {name}")


if __name__ == "__main__":
    main()
