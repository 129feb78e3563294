"""Neural vs Stanley vs linear MPC on the shipped kinematic and dynamic candidates (paper
Figs. 4 and 5a, issue 14): per controller the share of trajectories that leave the *neural*
policy's barrier {B ≥ 0} (the paper's escape rate) and that reach the unsafe set, under random
and greedy worst-case curvature, with Wilson 95 % intervals; tracking on the fixed evaluation
path; the wall time of one control decision (MPC: one condensed QP, measured here, never
asserted). Then the certified comparison: each controller against *its own* barrier
(``certificates/baselines/``; the neural ones are the shipped rows) — the certificate's
verdict and ε, the safe set's share of the domain, and the escape rate from inside it.

Initial states: uniform over the barrier's domain × the hidden box, kept where B ≥ 0
(``abfcert evaluate``'s default). Every controller runs ``--n`` (1,000) trajectories (MPC:
one QP per state and step, three with the worst-case adversary, which tries both curvature
extremes; ``--n-mpc`` may lower it), its initial states a different draw of the same
distribution when the counts differ.

Prints two tables and writes ``benchmarks/results/controller_comparison.json`` and, per
system, the evaluation file ``evaluation_<system>.json`` (``abfcert report --evaluation``
draws it beside the candidate's certificate). Single-threaded BLAS.
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import base64  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "controller_comparison.json"
ROWS = {
    "kinematic": ROOT / "certificates" / "kinematic" / "candidate.json",
    "dynamic": ROOT / "certificates" / "dynamic" / "candidate.json",
}
# each controller's own barrier: (candidate, certificate, transitions or None) per certificate
BL = "certificates/baselines"
OWN: dict[tuple[str, str], list[tuple[str, str]]] = {
    ("kinematic", "neural"): [("certificates/kinematic/candidate.json",
                               "certificates/kinematic/certificate.json")],
    ("kinematic", "stanley"): [(f"{BL}/kinematic-stanley/candidate.json",
                                f"{BL}/kinematic-stanley/certificate.json")],
    ("kinematic", "mpc"): [(f"{BL}/kinematic-mpc/candidate.json",
                            f"{BL}/kinematic-mpc/sampled.cert.json")],
    ("dynamic", "neural"): [("certificates/dynamic/candidate.json",
                             "certificates/dynamic/interval.cert.json"),
                            ("certificates/dynamic/candidate.json",
                             "certificates/dynamic/sampled.cert.json")],
    ("dynamic", "stanley"): [(f"{BL}/dynamic-stanley/candidate.json",
                              f"{BL}/dynamic-stanley/sampled.cert.json")],
    ("dynamic", "mpc"): [(f"{BL}/dynamic-mpc/candidate.json",
                          f"{BL}/dynamic-mpc/sampled.cert.json")],
}  # fmt: skip


def _verdict(cert: Path) -> dict[str, Any]:
    """The certificate's verdict (the signed payload, read without verifying: the shipped
    certificates are verified by tests/test_shipped.py)."""
    import base64

    pred = json.loads(base64.b64decode(json.loads(cert.read_text())["payload"]))["predicate"]
    v = pred["verdict"]
    summary = v.get("summary") or f"{v['evidence']} {v['klass']} (ε = {100 * v['epsilon']:.3g} %)"
    return {"summary": summary, "evidence": v["evidence"], "klass": v["klass"],
            "epsilon": v["epsilon"]}  # fmt: skip


def _safe_share(candidate: Path, n: int = 200_000) -> float:
    """Monte Carlo share of the barrier's domain (observed dimensions) with B ≥ 0."""
    import numpy as np

    from abfcert.check.problem import compile_candidate
    from abfcert.schema import load_candidate

    c = load_candidate(candidate.read_bytes())
    p = compile_candidate(c)
    x = np.random.default_rng(0).uniform(c.domain.lo, c.domain.hi, (n, len(c.domain.dims)))
    return float(np.mean(p.barrier.points(x) >= 0))


def _own(system: str, controller: str, n: int, seconds: float, seed: int) -> list[dict[str, Any]]:
    """The controller against each of its own barriers: the certificate's verdict and mode,
    the safe set's share of the domain, and the escape rates from inside it (worst and
    random κ; MPC is evaluated by name, its candidate's controller being external)."""
    from abfcert.learn.evaluate import evaluate
    from abfcert.schema import load_candidate

    out = []
    for cand_rel, cert_rel in OWN.get((system, controller), []):
        cand, cert = ROOT / cand_rel, ROOT / cert_rel
        if not (cand.is_file() and cert.is_file()):
            raise SystemExit(
                f"missing {cand_rel} or {cert_rel} (see certificates/baselines/README.md)"
            )
        data = cand.read_bytes()
        c = load_candidate(data)
        name = "mpc" if c.controller.kind == "external" else "neural"
        ev, _ = evaluate(c, data, [name], n=n, seconds=seconds, seed=seed, show=False)
        own = ev.model_dump(mode="json")["controllers"][0]
        pred = json.loads(base64.b64decode(json.loads(cert.read_text())["payload"]))["predicate"]
        eps = pred["epsilon"]
        out.append({
            "certificate": cert_rel,
            "mode": pred["settings"]["mode"],
            **_verdict(cert),
            "certified_percent": None if eps["cells"] is None else 100 * (1 - eps["cells"]),
            "worst_class_certified_percent": (
                None if eps["verdict_value"] is None else 100 * (1 - eps["verdict_value"])
            ),
            "safe_share_of_domain": _safe_share(cand),
            "escaped_own": {sc["kappa"]: sc["escaped"] for sc in own["scenarios"]},
        })  # fmt: skip
    return out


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


def _pct(x: float | None) -> str:
    return "—" if x is None else f"{x:.2f} %"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--n-mpc", type=int, default=None, help="MPC trajectories [default: --n]")
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--systems", default="kinematic,dynamic")
    ap.add_argument("--quiet", action="store_true")
    ap.add_argument(
        "--own",
        action="append",
        default=[],
        metavar="SYSTEM:CONTROLLER:CANDIDATE:CERTIFICATE",
        help="another controller's own barrier (e.g. a Stanley candidate and its certificate)",
    )
    args = ap.parse_args()
    for spec in args.own:
        system, ctrl, cand, cert = spec.split(":")
        OWN[(system, ctrl)] = [(str(Path(cand).resolve()), str(Path(cert).resolve()))]
    n_mpc = args.n if args.n_mpc is None else args.n_mpc

    from abfcert.learn.evaluate import evaluate
    from abfcert.schema import load_candidate

    rows, runs = [], {}
    t0 = time.monotonic()
    for system in args.systems.split(","):
        data = ROWS[system].read_bytes()
        cand = load_candidate(data)
        groups = [("neural,stanley,stanley_noff,mpc", args.n)] if n_mpc == args.n else [
            ("neural,stanley,stanley_noff", args.n), ("mpc", n_mpc)
        ]  # fmt: skip
        for names, n in groups:
            t = time.monotonic()
            ev, _ = evaluate(
                cand, data, names.split(","), n=n, seconds=args.seconds, seed=args.seed,
                show=not args.quiet,
            )  # fmt: skip
            doc = ev.model_dump(mode="json")
            runs[f"{system}:{names}"] = {"wall_seconds": round(time.monotonic() - t, 1)}
            if len(groups) == 1:  # the whole comparison in one file: abfcert report --evaluation
                ev_path = OUT.with_name(f"evaluation_{system}.json")
                ev_path.write_text(json.dumps(doc, separators=(",", ":")) + "\n")
            for c in doc["controllers"]:
                row = _row(system, c)
                row["own_barrier"] = _own(system, c["name"], args.n, args.seconds, args.seed)
                rows.append(row)
    print("Escapes from the neural policy's barrier (paper Fig. 5a), tracking, decision time")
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
    print("\nEach controller against its own barrier (certified comparison)")
    print(
        f"{'system':9} {'controller':13} {'mode':8} {'verdict':38} {'certified':>10} "
        f"{'worst cls':>10} {'safe set':>9} {'escapes own (worst κ)':>22}"
    )
    for r in rows:
        for o in r["own_barrier"]:
            w = o["escaped_own"]["worst"]
            print(
                f"{r['system']:9} {r['controller']:13} {o['mode']:8} "
                f"{o['evidence'] + ' ' + o['klass']:38} {_pct(o['certified_percent']):>10} "
                f"{_pct(o['worst_class_certified_percent']):>10} "
                f"{100 * o['safe_share_of_domain']:8.1f}% {w['count']:>8}/{w['n']}"
            )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    doc = {
        "benchmark": "controller_comparison",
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
