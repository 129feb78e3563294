"""Stage 3: the barrier network and loss (5) of the paper, in torch.

``B(x) = w₂ · tanh(W₁ (x − c)/r + b₁) + b₂`` (1 × 256 tanh) over the barrier's (observed)
dimensions, ``c``, ``r`` the domain's centre and half-widths (fixed, exported as the input
map). Loss (5), with optional margins ``m``
(0 gives the paper's loss exactly) and ``φ(z) = max(z, 0)``::

    L(θ) = w_s mean_s φ(m_s − B(x_s)) + w_u mean_u φ(m_u + B(x_u))
         + w_l mean_s φ(m_l − L̂B(x_s) − γ B(x_s))

with the black-box Lie derivative along transitions ``L̂B(s) = min_k (B(s'_k) − B(s))/Δt``
over the recorded successors ``s'_k`` of ``s`` (one per extreme curvature: the worst case).
Margins matter because the checker proves strict inequalities with interval bounds.
A small L2 penalty on the weights keeps B smooth (interval bounds grow with curvature).

Optionally (``boundary`` states, with their own successors) the Lie term is also charged on
states where the checker looks for it rather than only on safe ones: the counterexamples of
the adversarial loop, whatever their kNN label (beyond the paper; for a barrier over
observations whose zero level lies outside the recorded data, kNN labels every counterexample
unsafe, and the paper's loss then never asks for L_f B > 0 where it is checked):
``w_l mean_b φ(m_l − L̂B(x_b))`` — without the γB of the safe term, which would reward raising
B on states labelled unsafe.

Optionally (``band`` states spread over the whole domain, with their successors) the Lie term
is charged on those that lie near the current zero level, ``|B(x_b)| < w_band`` (the set
re-read at every step, B detached), whatever their label: the condition where the check asks
for it, L̂B > 0 on {B = 0}, at the synthesized hidden states the sampled mode will use:
``w_b Σ_b 1[|B| < w_band] φ(m_b − L̂B(x_b)) / max(1, Σ_b 1[|B| < w_band])``, the batches
drawn from the band states with |B| < 4 w_band when training starts (a round moves the
level by less than that).

Optionally (``initial`` states, a subset of the initial set: its vertices, surface and the
adversarial loop's probes) a term of their own, ``w_i mean_i φ(m_i − B(x_i))``, on a batch of
their own: among the safe states they are a few thousand of tens of thousands, and the rounds'
counterexamples, which outnumber them more each round, trade them away (measured in 5-D: the
initial box's corners fall out of {B ≥ 0} from the third round on, and the check then proves
the candidate rejected whatever its ε). Likewise (``unsafe_boxes`` states, points of the
unsafe boxes) ``w_o mean_o φ(m_o + B(x_o))``: held inside, the initial box pushes {B ≥ 0}
out until the rounds trade the unsafe boxes' inner faces away instead; and (``faces``, points
of ∂D) ``w_f mean_f φ(m_f + B(x_f))``, the enclosure rule's anchors, for the same reason.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class LossWeights:
    w_s: float = 1.0
    w_u: float = 1.0
    w_l: float = 1.0
    gamma: float = 1.0
    m_s: float = 0.05
    m_u: float = 0.05
    m_l: float = 0.5
    l2: float = 1e-5


def make_net(lo: np.ndarray, hi: np.ndarray, hidden: int = 256, seed: int = 0) -> Any:
    import torch

    class BarrierNet(torch.nn.Module):
        """``B`` with fixed input normalisation onto [−1, 1]^d."""

        def __init__(self) -> None:
            super().__init__()
            self.register_buffer("offset", torch.tensor(0.5 * (lo + hi), dtype=torch.float32))
            self.register_buffer("scale", torch.tensor(0.5 * (hi - lo), dtype=torch.float32))
            self.hidden = torch.nn.Linear(lo.size, hidden)
            self.out = torch.nn.Linear(hidden, 1)

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            z = (x - self.offset) / self.scale
            return self.out(torch.tanh(self.hidden(z)))[..., 0]  # type: ignore[no-any-return]

    torch.manual_seed(seed)
    return BarrierNet()


@dataclass(frozen=True)
class BandLoss:
    """The band's Lie term (see above): charged where |B| < ``width``, ``weight`` w_b, margin
    ``margin`` m_b."""

    width: float
    weight: float = 1.0
    margin: float = 0.5


@dataclass(frozen=True)
class AnchorLoss:
    """An anchor set's term (initial box, unsafe boxes or ∂D, see above): weight ``w``, margin
    ``m``."""

    weight: float
    margin: float = 0.2


@dataclass
class TrainingSet:
    """Safe states with their successors (shape (N_s, K, d)), unsafe states, Δt; all over the
    barrier's dimensions (observations)."""

    safe: np.ndarray
    successors: np.ndarray
    unsafe: np.ndarray
    dt: float
    boundary: np.ndarray | None = None  # states charged the Lie term only (see above)
    boundary_successors: np.ndarray | None = None
    band: np.ndarray | None = None  # states charged the Lie term near {B = 0} (see above)
    band_successors: np.ndarray | None = None
    initial: np.ndarray | None = None  # states charged the initial term (see above)
    unsafe_boxes: np.ndarray | None = None  # states charged the unsafe boxes' term
    faces: np.ndarray | None = None  # states of ∂D charged the faces' term

    def add(
        self,
        safe: np.ndarray,
        successors: np.ndarray,
        unsafe: np.ndarray,
        boundary: np.ndarray | None = None,
        boundary_successors: np.ndarray | None = None,
        initial: np.ndarray | None = None,
        unsafe_boxes: np.ndarray | None = None,
        faces: np.ndarray | None = None,
    ) -> TrainingSet:
        b, bs = self.boundary, self.boundary_successors
        if boundary is not None and boundary.shape[0]:
            assert boundary_successors is not None
            b = boundary if b is None else np.concatenate([b, boundary])
            bs = boundary_successors if bs is None else np.concatenate([bs, boundary_successors])
        return TrainingSet(
            np.concatenate([self.safe, safe]),
            np.concatenate([self.successors, successors]),
            np.concatenate([self.unsafe, unsafe]),
            self.dt,
            b,
            bs,
            self.band,
            self.band_successors,
            _cat(self.initial, initial),
            _cat(self.unsafe_boxes, unsafe_boxes),
            _cat(self.faces, faces),
        )


def _cat(a: np.ndarray | None, b: np.ndarray | None) -> np.ndarray | None:
    if b is None or not b.shape[0]:
        return a
    return b if a is None else np.concatenate([a, b])


def loss_terms(net: Any, data: dict[str, Any], w: LossWeights) -> dict[str, Any]:
    """The three terms of loss (5) (each already weighted) and the L2 penalty (and the
    boundary states' Lie term, when there are any)."""
    import torch

    xs, succ, xu = data["safe"], data["successors"], data["unsafe"]
    b_s = net(xs)
    b_next = net(succ)  # (N_s, K)
    lie = ((b_next - b_s[:, None]) / data["dt"]).min(dim=1).values
    relu = torch.nn.functional.relu
    terms = {
        "safe": w.w_s * relu(w.m_s - b_s).mean(),
        "unsafe": w.w_u * relu(w.m_u + net(xu)).mean(),
        "lie": w.w_l * relu(w.m_l - lie - w.gamma * b_s).mean(),
        "l2": w.l2 * sum((p**2).sum() for n, p in net.named_parameters() if "weight" in n),
    }
    if "boundary" in data:
        b_b = net(data["boundary"])
        lie_b = ((net(data["boundary_successors"]) - b_b[:, None]) / data["dt"]).min(dim=1).values
        terms["boundary_lie"] = w.w_l * relu(w.m_l - lie_b).mean()
    if "band" in data:
        b_n = net(data["band"])
        bl: BandLoss = data["band_loss"]
        near = (b_n.detach().abs() < bl.width).float()
        lie_n = ((net(data["band_successors"]) - b_n[:, None]) / data["dt"]).min(dim=1).values
        terms["band_lie"] = (
            bl.weight * (near * relu(bl.margin - lie_n)).sum() / near.sum().clamp(min=1.0)
        )
    for key, sign in ANCHOR_SIGNS:
        if key in data:
            al: AnchorLoss = data[key + "_loss"]
            terms[key] = al.weight * relu(al.margin - sign * net(data[key])).mean()
    return terms


ANCHOR_SIGNS = (("initial", 1.0), ("unsafe_boxes", -1.0), ("faces", -1.0))  # B's sign there
ANCHOR_KEYS = tuple(k for k, _ in ANCHOR_SIGNS)


def to_tensors(
    ts: TrainingSet,
    band: BandLoss | None = None,
    initial: AnchorLoss | None = None,
    unsafe_boxes: AnchorLoss | None = None,
    faces: AnchorLoss | None = None,
) -> dict[str, Any]:
    import torch

    out = {
        "safe": torch.tensor(ts.safe, dtype=torch.float32),
        "successors": torch.tensor(ts.successors, dtype=torch.float32),
        "unsafe": torch.tensor(ts.unsafe, dtype=torch.float32),
        "dt": ts.dt,
    }
    if ts.boundary is not None and ts.boundary.shape[0]:
        assert ts.boundary_successors is not None
        out["boundary"] = torch.tensor(ts.boundary, dtype=torch.float32)
        out["boundary_successors"] = torch.tensor(ts.boundary_successors, dtype=torch.float32)
    if band is not None and ts.band is not None and ts.band.shape[0]:
        assert ts.band_successors is not None
        out["band"] = torch.tensor(ts.band, dtype=torch.float32)
        out["band_successors"] = torch.tensor(ts.band_successors, dtype=torch.float32)
        out["band_loss"] = band
    for key, loss in zip(ANCHOR_KEYS, (initial, unsafe_boxes, faces), strict=True):
        x = getattr(ts, key)
        if loss is not None and x is not None and x.shape[0]:
            out[key] = torch.tensor(x, dtype=torch.float32)
            out[key + "_loss"] = loss
    return out


def _take(
    data: dict[str, Any],
    i_s: Any,
    i_u: Any,
    i_b: Any = None,
    i_n: Any = None,
    i_a: dict[str, Any] | None = None,
) -> dict[str, Any]:
    out = {
        "safe": data["safe"][i_s],
        "successors": data["successors"][i_s],
        "unsafe": data["unsafe"][i_u],
        "dt": data["dt"],
    }
    if i_b is not None:
        out["boundary"] = data["boundary"][i_b]
        out["boundary_successors"] = data["boundary_successors"][i_b]
    if i_n is not None:
        out["band"] = data["band"][i_n]
        out["band_successors"] = data["band_successors"][i_n]
        out["band_loss"] = data["band_loss"]
    for key, idx in (i_a or {}).items():
        out[key] = data[key][idx]
        out[key + "_loss"] = data[key + "_loss"]
    return out


def train(
    net: Any,
    ts: TrainingSet,
    w: LossWeights,
    steps: int,
    lr: float = 3e-3,
    *,
    batch: int = 2048,
    seed: int = 0,
    on_step: Any = None,
    band: BandLoss | None = None,
    initial: AnchorLoss | None = None,
    unsafe_boxes: AnchorLoss | None = None,
    faces: AnchorLoss | None = None,
) -> dict[str, float]:
    """Adam on loss (5) over random mini-batches of ``batch`` safe and ``batch`` unsafe states
    (the full set when smaller); warm start: ``net`` continues from its weights."""
    import torch

    torch.set_num_threads(1)
    data = to_tensors(ts, band, initial, unsafe_boxes, faces)
    gen = torch.Generator().manual_seed(seed)
    n_s, n_u = data["safe"].shape[0], data["unsafe"].shape[0]
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    last: dict[str, float] = {}
    pool_n = None
    if "band" in data:  # the batches come from the band states near the zero level now
        with torch.no_grad():
            pool_n = torch.nonzero(net(data["band"]).abs() < 4 * band.width)[:, 0]
        if pool_n.numel() == 0:
            pool_n = torch.arange(data["band"].shape[0])
    for i in range(steps):
        i_s = torch.randint(n_s, (min(batch, n_s),), generator=gen)
        i_u = torch.randint(n_u, (min(batch, n_u),), generator=gen)
        i_b = None
        if "boundary" in data:
            n_b = data["boundary"].shape[0]
            i_b = torch.randint(n_b, (min(batch, n_b),), generator=gen)
        i_n = None
        if pool_n is not None:
            i_n = pool_n[
                torch.randint(pool_n.numel(), (min(batch, pool_n.numel()),), generator=gen)
            ]
        i_a = {}
        for key, _ in ANCHOR_SIGNS:
            if key in data:
                n_a = data[key].shape[0]
                i_a[key] = torch.randint(n_a, (min(batch, n_a),), generator=gen)
        opt.zero_grad()
        terms = loss_terms(net, _take(data, i_s, i_u, i_b, i_n, i_a), w)
        total = sum(terms.values())
        total.backward()  # type: ignore[union-attr]
        opt.step()
        if on_step is not None:
            on_step(i)
    with torch.no_grad():
        terms = loss_terms(net, data, w)
        last = {k: float(v.detach()) for k, v in terms.items()}
        last["total"] = sum(last.values())
        last["safe_inside"] = float((net(data["safe"]) >= 0).float().mean())
        last["unsafe_outside"] = float((net(data["unsafe"]) < 0).float().mean())
        if "initial" in data:
            last["initial_inside"] = float((net(data["initial"]) >= 0).float().mean())
        if "unsafe_boxes" in data:
            last["unsafe_boxes_outside"] = float((net(data["unsafe_boxes"]) < 0).float().mean())
        if "faces" in data:
            last["faces_outside"] = float((net(data["faces"]) < 0).float().mean())
    return last
