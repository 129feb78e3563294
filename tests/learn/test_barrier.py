"""Loss (5): zero exactly when the sampled conditions hold with their margins."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from abfcert.learn.barrier import (  # noqa: E402
    AnchorLoss,
    BandLoss,
    LossWeights,
    TrainingSet,
    loss_terms,
    make_net,
    to_tensors,
    train,
)
from abfcert.learn.export import barrier_block  # noqa: E402
from abfcert.learn.quickcheck import barrier_screen  # noqa: E402

pytestmark = pytest.mark.learn
LO, HI = np.array([-3.0, -1.0, 24.0]), np.array([3.0, 1.0, 36.0])


class Affine(torch.nn.Module):
    """B(x) = c − x_0 (a known function, to check each term by hand)."""

    def __init__(self, c: float) -> None:
        super().__init__()
        self.c = c
        self.dummy = torch.nn.Linear(1, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.c - x[..., 0]


def test_terms_by_hand() -> None:
    net = Affine(1.0)
    safe = np.array([[0.0, 0.0, 30.0], [0.95, 0.0, 30.0]])
    # the worst successor moves +0.01 in d_e
    succ = np.stack([safe + np.array([0.01, 0, 0]), safe - np.array([0.001, 0, 0])], axis=1)
    unsafe = np.array([[2.0, 0.0, 30.0], [1.02, 0.0, 30.0]])
    w = LossWeights(w_s=1, w_u=1, w_l=1, gamma=1.0, m_s=0.1, m_u=0.05, m_l=0.5, l2=0.0)
    t = loss_terms(net, to_tensors(TrainingSet(safe, succ, unsafe, 0.01)), w)
    # B(safe) = 1, 0.05: only the second misses m_s by 0.05 → mean 0.025
    assert float(t["safe"]) == pytest.approx(0.025, abs=1e-6)
    # B(unsafe) = −1, −0.02: the second misses m_u by 0.03 → 0.015
    assert float(t["unsafe"]) == pytest.approx(0.015, abs=1e-6)
    # worst FD Lie = −1 at both; −L − γB + m = 1 − 1 + 0.5 and 1 − 0.05 + 0.5 → mean 0.975
    assert float(t["lie"]) == pytest.approx(0.975, abs=1e-5)


def test_paper_loss_is_zero_on_a_satisfied_set() -> None:
    net = Affine(1.0)
    safe = np.array([[0.0, 0.0, 30.0]])
    succ = np.stack([safe - [0.01, 0, 0]] * 2, axis=1)  # B increases: L = +1
    unsafe = np.array([[2.0, 0.0, 30.0]])
    paper = LossWeights(m_s=0.0, m_u=0.0, m_l=0.0, l2=0.0)
    t = loss_terms(net, to_tensors(TrainingSet(safe, succ, unsafe, 0.01)), paper)
    assert all(float(v.detach()) == 0.0 for v in t.values())


def test_training_separates_a_toy_set() -> None:
    rng = np.random.default_rng(0)
    safe = rng.uniform([-1, -0.3, 27], [1, 0.3, 33], size=(400, 3))
    succ = np.stack([safe * [0.99, 0.99, 1] + [0, 0, 0.0]] * 2, axis=1)  # contracting
    unsafe = rng.uniform(LO, HI, size=(2000, 3))
    unsafe = unsafe[
        (np.abs(unsafe[:, 0]) > 1.6)
        | (np.abs(unsafe[:, 1]) > 0.5)
        | (np.abs(unsafe[:, 2] - 30) > 4.5)
    ]
    net = make_net(LO, HI, hidden=32)
    out = train(net, TrainingSet(safe, succ, unsafe, 0.01), LossWeights(), 400, lr=1e-2, batch=512)
    assert out["safe_inside"] > 0.99 and out["unsafe_outside"] > 0.99


def test_screen_gradient_matches_autograd() -> None:
    net = make_net(LO, HI, hidden=16, seed=1)
    x = np.random.default_rng(1).uniform(LO, HI, size=(64, 3))
    _, g = barrier_screen(barrier_block(net), x)
    xt = torch.tensor(x, dtype=torch.float32, requires_grad=True)
    net(xt).sum().backward()
    assert np.allclose(g, xt.grad.numpy(), rtol=1e-4, atol=1e-5)


def test_band_term_charges_only_states_near_the_zero_level() -> None:
    """The band's Lie term reads only states with |B| < w_band, whatever their label, with
    its own margin, averaged over those states."""
    net = Affine(1.0)  # zero level at d_e = 1
    safe = np.array([[0.0, 0.0, 30.0]])
    succ = np.stack([safe - [0.01, 0, 0]] * 2, axis=1)
    unsafe = np.array([[2.0, 0.0, 30.0]])
    band = np.array([[0.99, 0.0, 30.0], [1.02, 0.0, 30.0], [0.0, 0.0, 30.0], [2.0, 0.0, 30.0]])
    # near the level: one moves outward (L = −1), one inward (L = +2); the far ones move out
    step = np.array([[0.01, 0, 0], [-0.02, 0, 0], [0.05, 0, 0], [0.05, 0, 0]])
    band_succ = np.stack([band + step, band + step / 2], axis=1)
    ts = replace(TrainingSet(safe, succ, unsafe, 0.01), band=band, band_successors=band_succ)
    w = LossWeights(m_l=0.5, l2=0.0)
    t = loss_terms(net, to_tensors(ts, BandLoss(width=0.05, weight=2.0, margin=1.5)), w)
    # worst successor: L = −1 and +1 (the half step of the inward one); charged 2.5 and 0.5
    assert float(t["band_lie"]) == pytest.approx(2.0 * (2.5 + 0.5) / 2, abs=1e-5)
    assert "band_lie" not in loss_terms(net, to_tensors(ts), w)  # off without a BandLoss


def test_band_states_survive_adding_round_data() -> None:
    band = np.zeros((3, 3))
    ts = replace(
        TrainingSet(np.zeros((1, 3)), np.zeros((1, 2, 3)), np.ones((1, 3)), 0.01),
        band=band,
        band_successors=np.zeros((3, 2, 3)),
    )
    out = ts.add(np.zeros((2, 3)), np.zeros((2, 2, 3)), np.ones((2, 3)))
    assert out.band is band and out.safe.shape[0] == 3


def test_initial_term_charges_the_initial_states_with_its_own_weight_and_margin() -> None:
    net = Affine(1.0)
    safe = np.array([[0.0, 0.0, 30.0]])
    succ = np.stack([safe - [0.01, 0, 0]] * 2, axis=1)
    unsafe = np.array([[2.0, 0.0, 30.0]])
    # B = 1 − d_e: 1.0, 0.9 and −0.2 against m_i = 0.5
    init = np.array([[0.0, 0.0, 30.0], [0.1, 0.0, 30.0], [1.2, 0.0, 30.0]])
    ts = replace(TrainingSet(safe, succ, unsafe, 0.01), initial=init)
    w = LossWeights(l2=0.0)
    t = loss_terms(net, to_tensors(ts, initial=AnchorLoss(weight=4.0, margin=0.5)), w)
    assert float(t["initial"]) == pytest.approx(4.0 * 0.7 / 3, abs=1e-6)
    assert "initial" not in loss_terms(net, to_tensors(ts), w)  # off without an AnchorLoss
    # kept, and grown, by the rounds' additions
    more = ts.add(np.zeros((2, 3)), np.zeros((2, 2, 3)), np.ones((2, 3)), initial=init[:1])
    assert more.initial is not None and more.initial.shape[0] == 4
    assert ts.add(np.zeros((2, 3)), np.zeros((2, 2, 3)), np.ones((2, 3))).initial is init
    # the unsafe boxes' term: B = −1, 0.5 against m_o = 0.25 → φ(0.25 − 1) = 0, φ(0.75)
    boxes = replace(ts, unsafe_boxes=np.array([[2.0, 0.0, 30.0], [0.5, 0.0, 30.0]]))
    t = loss_terms(net, to_tensors(boxes, unsafe_boxes=AnchorLoss(2.0, 0.25)), w)
    assert float(t["unsafe_boxes"]) == pytest.approx(2.0 * 0.75 / 2, abs=1e-6)
    assert "initial" not in t


def test_initial_term_holds_initial_states_the_other_data_outvote() -> None:
    """Initial states inside a crowd of unsafe states: the safe term alone gives them up, the
    initial term with its own batch keeps them inside {B ≥ 0}."""
    rng = np.random.default_rng(0)
    safe = rng.uniform([-1, -0.3, 27], [1, 0.3, 33], size=(400, 3))
    init = rng.uniform([1.2, -0.1, 29], [1.4, 0.1, 31], size=(20, 3))
    unsafe = rng.uniform([1.1, -0.3, 27], [1.5, 0.3, 33], size=(4000, 3))
    both = np.concatenate([safe, init])
    plain = TrainingSet(both, np.stack([both * [0.99, 0.99, 1]] * 2, axis=1), unsafe, 0.01)
    held = replace(plain, initial=init)
    x = torch.tensor(init, dtype=torch.float32)
    net_a, net_b = make_net(LO, HI, hidden=32), make_net(LO, HI, hidden=32)
    a = train(net_a, plain, LossWeights(), 400, lr=1e-2, batch=512)
    b = train(net_b, held, LossWeights(), 400, lr=1e-2, batch=512, initial=AnchorLoss(20.0))
    with torch.no_grad():
        assert float((net_a(x) >= 0).float().mean()) < 0.5  # given up without the term
        inside = float((net_b(x) >= 0).float().mean())
    assert b["initial_inside"] == inside == 1.0
    assert "initial_inside" not in a
