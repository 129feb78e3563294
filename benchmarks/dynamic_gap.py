"""The dynamic row: why the sound (interval) share is far below the sampled estimate, and what
each attack on the gap gives.

On one candidate (default ``certificates/dynamic/candidate.json``):

1. **Where and which term.** Over the boundary cells of the interval check (no refinement), the
   worst-case Lie lower bound ``Σ min(G_i × F_i)`` split into its d_e and θ_e terms, and the
   share certified when one hidden state is *pinned* to the value the sampled mode uses at that
   cell (its nearest recorded state) while the others range over H — which part of H costs
   the most.
2. **Smaller boxes.** H shrunk about the recorded states' median (and the issue's initial
   hidden box): the certified share (interval, depth 0) and whether any face of H is proved.
3. **Growing H until invariant.** :func:`abfcert.learn.hiddensearch.grow_box`.
4. **A cell-dependent tube** h ∈ [A o + c_lo, A o + c_hi] (affine in the observation o, fitted
   to the recorded states near {B = 0}, residual quantiles for the width): the certified share
   with the per-cell hidden ranges, and the share of cells where each tube face points inward
   (``ḣ_k − A_k·ȯ`` bounded over cell × tube × U × W). A float64 prototype of the argument,
   built on the checker's interval bounds but not outward-rounded end to end: an analysis,
   not a certificate.
5. **Training against the worst case over H** (``--train``): the barrier pipeline with every
   transition taken from the vertices of H (``lie_over_hidden``) and the interval quick check
   in the loop; both modes' shares of the resulting candidate.

Prints a table and writes ``benchmarks/results/dynamic_gap.json``.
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
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "dynamic_gap.json"
CANDIDATE = ROOT / "certificates" / "dynamic" / "candidate.json"


def _problem(data: bytes) -> tuple[Any, Any, np.ndarray, np.ndarray]:
    """The compiled candidate, its grid, and the boundary cells' boxes (interval
    classification)."""
    from abfcert.check.cells import CERTIFIED, classify
    from abfcert.check.grid import Grid
    from abfcert.check.problem import compile_candidate
    from abfcert.check.settings import Settings
    from abfcert.schema import load_candidate

    cand = load_candidate(data)
    p = compile_candidate(cand)
    grid = Grid.build(cand.domain.lo, cand.domain.hi, cand.grid.cells)
    status, _, _ = classify(p, grid, Settings(), np.arange(grid.n_cells, dtype=np.int64))
    lo, hi = grid.boxes(np.nonzero(status == CERTIFIED)[0])
    return p, grid, lo, hi


def _bounds(
    p: Any, lo: np.ndarray, hi: np.ndarray, h_lo: np.ndarray, h_hi: np.ndarray
) -> dict[str, np.ndarray]:
    """The checker's bounds over cell × per-cell hidden box × U × W: gradient, controls, f."""
    from abfcert.check.bounds import control_bounds, f_bounds, variable_boxes

    v_lo, v_hi = variable_boxes(p, lo, hi)
    cols = list(p.hidden_columns)
    v_lo[:, cols], v_hi[:, cols] = h_lo, h_hi
    _, _, g_lo, g_hi = p.barrier.value_and_gradient_bounds(lo, hi)
    u_lo, u_hi = control_bounds(p, v_lo, v_hi)
    f_lo, f_hi = f_bounds(p, v_lo, v_hi, u_lo, u_hi)
    return {"g_lo": g_lo, "g_hi": g_hi, "f_lo": f_lo, "f_hi": f_hi, "v_lo": v_lo, "v_hi": v_hi}


def _term_lower(b: dict[str, np.ndarray], p: Any, i: int) -> np.ndarray:
    """min(G_i × F_i) for the observed dimension i (the interval product's lower end)."""
    j = p.f_dims[i]
    g_lo, g_hi = b["g_lo"][:, i], b["g_hi"][:, i]
    f_lo, f_hi = b["f_lo"][:, j], b["f_hi"][:, j]
    return np.minimum.reduce([g_lo * f_lo, g_lo * f_hi, g_hi * f_lo, g_hi * f_hi])


def _lie_lower(b: dict[str, np.ndarray], p: Any) -> np.ndarray:
    from abfcert.interval.affine import dot_lower

    fd = list(p.f_dims)
    return dot_lower(b["g_lo"], b["g_hi"], b["f_lo"][:, fd], b["f_hi"][:, fd])  # type: ignore[no-any-return]


def _nearest_hidden(cand: dict[str, Any], p: Any, centres: np.ndarray) -> np.ndarray:
    """The sampled mode's hidden state per cell: that of the nearest recorded state."""
    from sklearn.neighbors import NearestNeighbors

    fs = np.array(cand["samples"]["full_states"]["points"])
    scale = p.domain_hi - p.domain_lo
    nn = NearestNeighbors(n_neighbors=1).fit((fs[:, list(p.f_dims)] - p.domain_lo) / scale)
    _, j = nn.kneighbors((centres - p.domain_lo) / scale)
    return fs[j[:, 0]][:, list(p.f_hidden)]  # type: ignore[no-any-return]


def which_term(data: bytes) -> dict[str, Any]:
    cand = json.loads(data)
    p, _, lo, hi = _problem(data)
    h_lo = np.broadcast_to(p.var_lo[list(p.hidden_columns)], (lo.shape[0], len(p.hidden)))
    h_hi = np.broadcast_to(p.var_hi[list(p.hidden_columns)], (lo.shape[0], len(p.hidden)))
    b = _bounds(p, lo, hi, h_lo.copy(), h_hi.copy())
    lie = _lie_lower(b, p)
    bad = lie <= 1e-9
    terms = {d: _term_lower(b, p, i) for i, d in enumerate(p.dims)}
    out: dict[str, Any] = {
        "boundary_cells": int(lo.shape[0]),
        "certified_share_depth0": float(np.mean(~bad)),
        "uncertified_with_negative_term": {d: int(np.sum(bad & (t < 0))) for d, t in terms.items()},
        "median_term_lower_on_uncertified": {
            d: float(np.median(t[bad])) if bad.any() else None for d, t in terms.items()
        },
    }
    nn = _nearest_hidden(cand, p, 0.5 * lo + 0.5 * hi)
    pinned = {}
    for k, name in enumerate(p.hidden):
        a, c = h_lo.copy(), h_hi.copy()
        a[:, k] = c[:, k] = nn[:, k]
        pinned[name] = float(np.mean(_lie_lower(_bounds(p, lo, hi, a, c), p) > 1e-9))
    out["certified_share_with_one_hidden_state_pinned_to_nearest_recorded"] = pinned
    all_pinned = _lie_lower(_bounds(p, lo, hi, nn, nn), p)
    out["certified_share_with_all_hidden_pinned"] = float(np.mean(all_pinned > 1e-9))
    return out


def _quick(data: bytes, workers: int) -> dict[str, Any]:
    import abfcert
    from abfcert.api import build_settings

    t = time.perf_counter()
    pred = abfcert.check(
        data, settings=build_settings(depth=0, near_boundary_only=True, workers=workers)
    ).predicate
    eps = pred.epsilon.cells
    return {
        "certified_percent_depth0": None if eps is None else 100 * (1 - eps),
        "boundary": pred.counts.boundary,
        "seconds": round(time.perf_counter() - t, 1),
    }


def smaller_boxes(cand: dict[str, Any], instance: Any, workers: int) -> list[dict[str, Any]]:
    from abfcert.learn.hiddensearch import face_report, with_box

    full = np.array(cand["samples"]["full_states"]["points"])[:, list(instance.hidden_columns)]
    mid = np.median(full, axis=0)
    lo0, hi0 = np.array(cand["hidden"]["lo"]), np.array(cand["hidden"]["hi"])
    boxes = [
        (f"H × {s:g}", mid + s * (lo0 - mid), mid + s * (hi0 - mid)) for s in (1.0, 0.5, 0.25, 0.1)
    ]
    cols = list(instance.hidden_columns)
    init = (np.array(instance.initial_lo)[cols], np.array(instance.initial_hi)[cols])
    boxes.append(("the initial hidden box", *init))
    out = []
    for name, lo, hi in boxes:
        data = with_box(cand, lo, hi)
        faces = face_report(data)
        inside = np.all((full >= lo) & (full <= hi), axis=1)
        out.append(
            {
                "box": name,
                "lo": lo.tolist(),
                "hi": hi.tolist(),
                **_quick(data, workers),
                "recorded_outside_share": float(1 - inside.mean()),
                "faces_failed": faces.failed,
                "face_cells": faces.cells,
            }
        )
    return out


def grow(cand: dict[str, Any], instance: Any) -> list[dict[str, Any]]:
    from abfcert.learn.hiddensearch import grow_box

    g = grow_box(instance, cand, step=0.5, max_iter=6)
    return [{"lo": f.lo, "hi": f.hi, "failed": f.failed, "cells": f.cells} for f in g.history]


def tube(data: bytes, instance: Any, q: float = 0.01) -> dict[str, Any]:
    """The affine tube prototype (see the module docstring)."""
    from abfcert.learn.hiddenbox import near_zero_level

    cand = json.loads(data)
    p, _, lo, hi = _problem(data)
    full = np.array(cand["samples"]["full_states"]["points"])
    near = near_zero_level(instance, cand["barrier"], full, 2.0)
    o, h = near[:, list(instance.obs_columns)], near[:, list(instance.hidden_columns)]
    design = np.c_[o, np.ones(o.shape[0])]
    coef, *_ = np.linalg.lstsq(design, h, rcond=None)  # (3, k)
    a = coef[:2].T  # (k, 2): slope of each hidden state in (d_e, θ_e)
    res = h - design @ coef
    c_lo, c_hi = coef[2] + np.quantile(res, q, axis=0), coef[2] + np.quantile(res, 1 - q, axis=0)
    # the tube's range over each cell (affine: its extremes at the cell's corners)
    span_lo = np.minimum(a[None] * lo[:, None, :], a[None] * hi[:, None, :]).sum(axis=2)
    span_hi = np.maximum(a[None] * lo[:, None, :], a[None] * hi[:, None, :]).sum(axis=2)
    t_lo = np.maximum(span_lo + c_lo, p.var_lo[list(p.hidden_columns)])
    t_hi = np.minimum(span_hi + c_hi, p.var_hi[list(p.hidden_columns)])
    b = _bounds(p, lo, hi, t_lo, t_hi)
    certified = float(np.mean(_lie_lower(b, p) > 1e-9))
    fd = list(p.f_dims)
    faces = {}
    for k, name in enumerate(instance.hidden):
        for upper in (False, True):
            f_lo_k, f_hi_k = t_lo.copy(), t_hi.copy()
            face = (
                (span_lo[:, k] + c_hi[k], span_hi[:, k] + c_hi[k])
                if upper
                else (
                    span_lo[:, k] + c_lo[k],
                    span_hi[:, k] + c_lo[k],
                )
            )
            f_lo_k[:, k], f_hi_k[:, k] = face
            bb = _bounds(p, lo, hi, f_lo_k, f_hi_k)
            j = p.f_hidden[k]
            # d/dt (h_k − A_k·o) = f_k − A_k·f_obs, bounded by interval products
            prod = np.minimum(a[k] * bb["f_lo"][:, fd], a[k] * bb["f_hi"][:, fd]).sum(axis=1)
            prod_hi = np.maximum(a[k] * bb["f_lo"][:, fd], a[k] * bb["f_hi"][:, fd]).sum(axis=1)
            # upper face: f_k's upper end minus (A_k·f_obs)'s lower end must be < 0;
            # lower face: f_k's lower end minus (A_k·f_obs)'s upper end must be > 0
            ok = bb["f_hi"][:, j] - prod < 0 if upper else bb["f_lo"][:, j] - prod_hi > 0
            faces[f"{name} {'hi' if upper else 'lo'}"] = float(np.mean(ok))
    return {
        "fit": "h ≈ A (d_e, θ_e) + c on the recorded states near {B = 0}",
        "slopes": {n: a[k].tolist() for k, n in enumerate(instance.hidden)},
        "residual_quantiles": {
            n: [float(np.quantile(res[:, k], q)), float(np.quantile(res[:, k], 1 - q))]
            for k, n in enumerate(instance.hidden)
        },
        "median_tube_width_per_cell": {
            n: float(np.median(t_hi[:, k] - t_lo[:, k])) for k, n in enumerate(instance.hidden)
        },
        "box_width": {
            n: float(p.var_hi[c] - p.var_lo[c])
            for n, c in zip(instance.hidden, p.hidden_columns, strict=True)
        },
        "certified_share_depth0": certified,
        "faces_inward_share": faces,
    }


def robust(
    block: dict[str, Any], cand: dict[str, Any], rounds: int, workers: int, scale: float
) -> dict[str, Any]:
    """The pipeline trained against the vertices of the candidate's H shrunk by ``scale``
    about the recorded states' median (the full H leaves no room: see smaller_boxes), with
    the interval quick check in the loop."""
    import tempfile

    from abfcert.learn import presets
    from abfcert.learn.adversarial import run_barrier
    from abfcert.learn.quickcheck import sampled_check
    from abfcert.learn.runfolder import RunFolder

    pre = presets.full(0, workers, "dynamic")
    cols = list(pre.instance.hidden_columns)
    mid = np.median(np.array(cand["samples"]["full_states"]["points"])[:, cols], axis=0)
    lo0, hi0 = np.array(cand["hidden"]["lo"]), np.array(cand["hidden"]["hi"])
    box = (
        tuple(float(v) for v in mid + scale * (lo0 - mid)),
        tuple(float(v) for v in mid + scale * (hi0 - mid)),
    )
    # without the band term, which trains toward the nearest-neighbour flow: the opposite of
    # the worst case over H that this attempt is about
    cfg = replace(
        pre.barrier,
        lie_over_hidden=box,
        loop_check="interval",
        max_rounds=rounds,
        final_depth=0,
        lie_band=0,
    )
    t = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        res = run_barrier(
            cfg,
            block,
            RunFolder(Path(d)),
            instance=pre.instance,
            show_progress=False,
            name="robust",
        )
    s = sampled_check(res.data, workers).predicate
    i = res.final.predicate
    return {
        "hidden_box": {"scale": scale, "lo": list(box[0]), "hi": list(box[1])},
        "rounds": len(res.rounds) - 1,
        "best_round": res.best_round,
        "interval_certified_percent_depth0": None
        if i.epsilon.cells is None
        else 100 * (1 - i.epsilon.cells),
        "interval_verdict": f"{i.verdict.evidence} {i.verdict.klass}",
        "sampled_certified_percent": None
        if s.epsilon.cells is None
        else 100 * (1 - s.epsilon.cells),
        "holdout_inside": i.separation.safe_holdout_inside.share,
        "round_log": [(e["round"], e["uncertified"], e["boundary"]) for e in res.rounds],
        "seconds": round(time.perf_counter() - t, 1),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--candidate", type=Path, default=CANDIDATE)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--train", action="store_true", help="also train against the worst case over H")
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--robust-scale", type=float, default=0.25, help="H shrink for --train")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()

    from abfcert.learn.instance import DYNAMIC

    data = args.candidate.read_bytes()
    cand = json.loads(data)
    res: dict[str, Any] = {
        "candidate": str(args.candidate),
        "load_average_1min_start": os.getloadavg()[0],
    }
    t = time.perf_counter()
    res["which_term"] = which_term(data)
    res["smaller_boxes"] = smaller_boxes(cand, DYNAMIC, args.workers)
    res["grow_until_invariant"] = grow(cand, DYNAMIC)
    res["tube"] = tube(data, DYNAMIC)
    if args.train:
        res["worst_case_training"] = robust(
            cand["controller"], cand, args.rounds, args.workers, args.robust_scale
        )
    res["seconds"] = round(time.perf_counter() - t, 1)
    _print(res)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(res, indent=1, allow_nan=False) + "\n")
    print(f"wrote {args.out}")


def _print(r: dict[str, Any]) -> None:
    w = r["which_term"]
    print(
        f"interval, depth 0: {100 * w['certified_share_depth0']:.1f} % of {w['boundary_cells']} boundary cells"
    )
    print(f"  uncertified cells with a negative term: {w['uncertified_with_negative_term']}")
    for k, v in w["certified_share_with_one_hidden_state_pinned_to_nearest_recorded"].items():
        print(f"  {k} pinned to the nearest recorded state: {100 * v:.1f} %")
    print(f"  all hidden pinned (no H): {100 * w['certified_share_with_all_hidden_pinned']:.1f} %")
    for b in r["smaller_boxes"]:
        failed = sum(1 for v in b["faces_failed"].values() if v)
        print(
            f"{b['box']:>24s}: certified {b['certified_percent_depth0']:.1f} %, recorded outside "
            f"{100 * b['recorded_outside_share']:.1f} %, faces not proved {failed}/6"
        )
    last = r["grow_until_invariant"][-1]
    print(f"grown H {last['lo']} .. {last['hi']}: failed {last['failed']}")
    tb = r["tube"]
    print(
        f"affine tube: certified {100 * tb['certified_share_depth0']:.1f} %, faces inward {tb['faces_inward_share']}"
    )
    if "worst_case_training" in r:
        x = r["worst_case_training"]
        print(
            f"trained against the worst case over H: interval {x['interval_certified_percent_depth0']}, "
            f"sampled {x['sampled_certified_percent']}"
        )


if __name__ == "__main__":
    main()
