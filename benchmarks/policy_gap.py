"""How much of the policy network's CROWN gap the cheap levers can remove, on the shipped 5-D
candidate (issue 13): the affine Lie bound carries the controls as ``M x + [gap]``, and on the
leaves refinement leaves open that gap is most of the width (certificates/dynamic-5d/README.md).

On leaves of 1/4 and 1/8 of a base cell centred on points of {B = 0} (over κ's whole interval),
per policy output (pre-squash), the median of:

* ``crown``: the gap as the check computes it (``output_linear_bounds``, the range over the
  box of ``(L − M)x + l`` and ``(U − M)x + u``, M = (L + U)/2);
* ``sampled``: the range of ``z(x) − M x`` at 4,000 uniform points of the leaf, the least any
  linear bounds with that M could reach (a lower estimate of it);
* ``alpha``: the gap with CROWN's lower ReLU slopes optimised per target (α-CROWN, 60 Adam
  steps on the gap's sum, in torch floats; every α ∈ [0, 1] is a valid relaxation);
* ``split k``: the worst gap over the 2^k cases of splitting the k unstable neurons with the
  largest triangle height × output weight (each case's neurons fixed active or inactive; each
  case's bound holds on its part of the leaf, so the worst case is the gap the Lie bound would
  meet), against an input split: the leaf halved once along each of its 6 axes (2^6 leaves).

Floats throughout (no outward rounding): this measures headroom, it certifies nothing. Prints
a table and writes ``benchmarks/results/policy_gap.json``. One thread.
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import itertools  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
OUT = ROOT / "benchmarks" / "results" / "policy_gap.json"
CANDIDATE = ROOT / "certificates" / "dynamic-5d" / "candidate.json"
FRACTIONS = (0.25, 0.125)
SPLITS = (2, 4, 6)


class Crown:
    """CROWN on a ReLU network with two hidden layers, in torch float64, with optional
    per-target lower slopes and neurons fixed active (+1) or inactive (−1)."""

    def __init__(self, net: Any) -> None:
        import torch

        self.w = [torch.tensor(layer.weight) for layer in net.layers]
        self.b = [torch.tensor(layer.bias) for layer in net.layers]
        assert len(self.w) == 3, "two hidden layers"

    def _relax(self, l: Any, u: Any, alpha: Any, force: Any) -> tuple[Any, Any, Any]:
        import torch

        act = (l >= 0) | (force > 0)
        dead = (u <= 0) | (force < 0)
        unst = ~act & ~dead
        s = torch.where(act, 1.0, torch.where(unst, u / (u - l).clamp_min(1e-300), 0.0))
        t = torch.where(unst, -s * l, 0.0)
        a_def = (u > -l).double()
        a = torch.where(act, 1.0, torch.where(unst, a_def if alpha is None else alpha, 0.0))
        return a, s, t

    def _back(
        self, a_mat: Any, c: Any, ls: list[Any], us: list[Any], alphas: list[Any], forces: list[Any]
    ) -> tuple[Any, Any]:
        import torch

        coef, const = a_mat, c
        for j in range(len(ls) - 1, -1, -1):
            al = alphas[j]
            a, s, t = self._relax(ls[j][:, None, :], us[j][:, None, :], al, forces[j][:, None, :])
            pos = coef >= 0
            const = const + (torch.where(pos, 0.0, coef) * t).sum(-1)
            coef = coef * torch.where(pos, a, s)
            const = const + coef @ self.b[j]
            coef = coef @ self.w[j]
        return coef, const

    @staticmethod
    def _min(coef: Any, const: Any, c: Any, r: Any) -> Any:
        return (coef * c[:, None, :]).sum(-1) - (coef.abs() * r[:, None, :]).sum(-1) + const

    def gap(
        self, lo: Any, hi: Any, alphas: dict[str, Any] | None = None, force: Any = None
    ) -> tuple[Any, Any, tuple[Any, ...]]:
        """The gap per output, M, and the layers' bounds (l1, u1, l2, u2)."""
        import torch

        al = alphas or {}
        n, w1 = lo.shape[0], self.w[0].shape[0]
        f = torch.zeros(n, 2 * w1) if force is None else force
        f1, f2 = f[:, :w1], f[:, w1:]
        c, r = 0.5 * (lo + hi), 0.5 * (hi - lo)
        z1c, z1r = c @ self.w[0].T + self.b[0], r @ self.w[0].abs().T
        l1, u1 = z1c - z1r, z1c + z1r
        a2 = torch.cat([self.w[1], -self.w[1]])[None].expand(n, -1, -1)
        c2 = torch.cat([self.b[1], -self.b[1]])[None].expand(n, -1)
        cf, cs = self._back(a2, c2, [l1], [u1], [al.get("a2")], [f1])
        low2 = self._min(cf, cs, c, r)
        k2 = self.w[1].shape[0]
        l2, u2 = low2[:, :k2], -low2[:, k2:]
        a3 = torch.cat([self.w[2], -self.w[2]])[None].expand(n, -1, -1)
        c3 = torch.cat([self.b[2], -self.b[2]])[None].expand(n, -1)
        cf, cs = self._back(a3, c3, [l1, l2], [u1, u2], [al.get("a31"), al.get("a32")], [f1, f2])
        k = self.w[2].shape[0]
        low, lc, upp, uc = cf[:, :k], cs[:, :k], -cf[:, k:], -cs[:, k:]
        d = upp - low
        g = (d * c[:, None, :]).sum(-1) + (d.abs() * r[:, None, :]).sum(-1) + (uc - lc)
        return g, 0.5 * (low + upp), (l1, u1, l2, u2)

    def forward(self, x: Any) -> Any:
        import torch

        h = x
        for i in range(3):
            h = h @ self.w[i].T + self.b[i]
            if i < 2:
                h = torch.relu(h)
        return h


def _alpha_gap(cr: Crown, lo: Any, hi: Any, steps: int = 60) -> Any:
    import torch

    _, _, (l1, u1, l2, u2) = cr.gap(lo, hi)
    n, w = l1.shape
    k2, k3 = 2 * cr.w[1].shape[0], 2 * cr.w[2].shape[0]
    par = {
        "a2": (u1 > -l1).double()[:, None, :].expand(n, k2, w).clone().requires_grad_(True),
        "a31": (u1 > -l1).double()[:, None, :].expand(n, k3, w).clone().requires_grad_(True),
        "a32": (u2 > -l2).double()[:, None, :].expand(n, k3, -1).clone().requires_grad_(True),
    }
    opt = torch.optim.Adam(par.values(), lr=0.1)
    best = None
    for _ in range(steps):
        g, _, _ = cr.gap(lo, hi, {k: v.clamp(0, 1) for k, v in par.items()})
        best = g.detach() if best is None else torch.minimum(best, g.detach())
        opt.zero_grad()
        g.sum().backward()
        opt.step()
    return best


def _split_gap(cr: Crown, lo: Any, hi: Any, k: int) -> Any:
    """The worst gap over the 2^k cases of the k highest-scoring unstable neurons."""
    import torch

    g0, _, (l1, u1, l2, u2) = cr.gap(lo, hi)
    n = lo.shape[0]

    def height(l: Any, u: Any) -> Any:
        return torch.where((l < 0) & (u > 0), -l * u / (u - l).clamp_min(1e-300), 0.0)

    out_w = cr.w[2].abs().sum(0)
    slope2 = torch.where(l2 >= 0, 1.0, torch.where(u2 > 0, u2 / (u2 - l2).clamp_min(1e-300), 0.0))
    score = torch.cat(
        [height(l1, u1) * ((out_w[None, :] * slope2) @ cr.w[1].abs()), height(l2, u2) * out_w],
        dim=1,
    )
    order = torch.argsort(score, dim=1, descending=True)
    rows = torch.arange(n)
    worst = torch.zeros_like(g0)
    for signs in itertools.product((1.0, -1.0), repeat=k):
        force = torch.zeros(n, score.shape[1])
        for i, sg in enumerate(signs):
            idx = order[:, i]
            force[rows, idx] = sg * (score[rows, idx] > 0).double()
        g, _, _ = cr.gap(lo, hi, force=force)
        worst = torch.maximum(worst, g)
    return worst


def _input_split_gap(cr: Crown, lo: Any, hi: Any) -> Any:
    """The worst gap over the 2^d sub-boxes of the leaf halved once along every axis."""
    import torch

    n, d = lo.shape
    mid = 0.5 * (lo + hi)
    worst = torch.zeros(n, cr.w[2].shape[0])
    for bits in itertools.product((0, 1), repeat=d):
        b = torch.tensor(bits, dtype=torch.bool)
        s_lo = torch.where(b, mid, lo)
        s_hi = torch.where(b, hi, mid)
        g, _, _ = cr.gap(s_lo, s_hi)
        worst = torch.maximum(worst, g)
    return worst


def _sampled_gap(cr: Crown, lo: Any, hi: Any, m: Any, n_pts: int, seed: int) -> Any:
    import torch

    gen = torch.Generator().manual_seed(seed)
    n, d = lo.shape
    pts = (
        lo[:, None, :]
        + torch.rand(n, n_pts, d, generator=gen, dtype=lo.dtype) * (hi - lo)[:, None, :]
    )
    z = cr.forward(pts.reshape(-1, d)).reshape(n, n_pts, -1)
    res = z - torch.einsum("nkj,nsj->nsk", m, pts)
    return res.amax(1) - res.amin(1)


def _med(t: Any) -> list[float]:
    return [round(float(v), 4) for v in np.median(t.detach().numpy(), axis=0)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--candidate", type=Path, default=CANDIDATE)
    ap.add_argument("--leaves", type=int, default=200, help="zero-level points (leaves)")
    ap.add_argument("--out", type=Path, default=OUT)
    a = ap.parse_args()

    import torch
    from disturbance_split import boundary_sample, zero_leaves

    from abfcert.check.settings import Settings

    torch.set_num_threads(1)
    torch.set_default_dtype(torch.float64)
    p, grid, x, _, _ = boundary_sample(a.candidate, 600, Settings(workers=1))
    pol = p.policy
    cr = Crown(pol.net)
    rows = []
    for frac in FRACTIONS:
        lo_v, hi_v = zero_leaves(p, grid, x[: a.leaves], frac)
        b_lo, b_hi = pol.normaliser.boxes(lo_v, hi_v)
        lo, hi = torch.tensor(b_lo), torch.tensor(b_hi)
        g0, m, _ = cr.gap(lo, hi)
        row: dict[str, Any] = {
            "leaf_edge_cells": frac,
            "leaves": int(lo.shape[0]),
            "crown": _med(g0),
            "sampled": _med(_sampled_gap(cr, lo, hi, m, 4000, 0)),
            "alpha": _med(_alpha_gap(cr, lo, hi)),
            "input_split_2^6": _med(_input_split_gap(cr, lo, hi)),
        }
        for k in SPLITS:
            row[f"split {k}"] = _med(_split_gap(cr, lo, hi, k))
        rows.append(row)
    keys = ["crown", "sampled", "alpha", *(f"split {k}" for k in SPLITS), "input_split_2^6"]
    print(f"{'leaf':>6}  " + "".join(f"{k:>18}" for k in keys))
    for r in rows:
        cells = "".join(f"{'/'.join(f'{v:.3f}' for v in r[k]):>18}" for k in keys)
        print(f"{r['leaf_edge_cells']:>6}  {cells}")
    rel = a.candidate.relative_to(ROOT) if a.candidate.is_absolute() else a.candidate
    a.out.write_text(json.dumps({"candidate": str(rel), "rows": rows}, indent=1) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
