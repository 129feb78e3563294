"""Issue 13's instance: the dynamic row's closed loop with the barrier over all five states,
and the learner's pipeline on it at toy size (the same code as the other rows)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("sklearn")

from abfcert.learn import presets
from abfcert.learn.adversarial import BarrierConfig, run_barrier
from abfcert.learn.env import DynamicPathTrackingEnv, make_env
from abfcert.learn.instance import DYNAMIC, DYNAMIC5
from abfcert.learn.runfolder import RunFolder
from abfcert.schema import load_candidate

from .helpers import dynamic_linear_controller

pytestmark = [pytest.mark.learn]


def test_the_instance_is_the_dynamic_row_over_every_state() -> None:
    assert DYNAMIC5.dims == DYNAMIC.states and DYNAMIC5.hidden == ()
    assert DYNAMIC5.model().equations == DYNAMIC.model().equations
    assert (DYNAMIC5.kappa, DYNAMIC5.policy_inputs) == (DYNAMIC.kappa, DYNAMIC.policy_inputs)
    assert (DYNAMIC5.initial_lo, DYNAMIC5.initial_hi) == (DYNAMIC.initial_lo, DYNAMIC.initial_hi)
    # the domain, with v_y and r widened (the enclosure needs it; instance.py)
    assert DYNAMIC5.domain_lo == (-3.0, -1.0, 6.0, -4.0, -1.5)
    assert DYNAMIC5.domain_hi == (3.0, 1.0, 14.0, 4.0, 1.5)
    assert DYNAMIC5.grid == (24, 16, 8, 16, 12)  # the cell widths
    # nothing hidden: the environment terminates outside the barrier's own domain
    assert (DYNAMIC5.state_lo == DYNAMIC5.lo).all() and (DYNAMIC5.state_hi == DYNAMIC5.hi).all()
    sets = DYNAMIC5.sets_block()
    assert sets["domain"]["dims"] == list(DYNAMIC.states)
    assert sets["initial"][0]["lo"] == list(DYNAMIC.initial_lo)
    assert isinstance(make_env(DYNAMIC5), DynamicPathTrackingEnv)


def test_the_env_terminates_when_v_y_leaves_the_domain() -> None:
    env = make_env(DYNAMIC5)
    env.reset(seed=0, options={"state": [0.0, 0.0, 10.0, -3.99, 1.4], "kappa": 0.0})
    # unsteered, −v_x r outweighs the tyres' restoring force and drives v_y out
    _, _, terminated, _, info = env.step(np.array([0.0, 0.0]))
    assert info["state"][3] < -4.0 and terminated
    env.reset(seed=0, options={"state": [0.0, 0.0, 10.0, 0.0, 0.0], "kappa": 0.0})
    assert not env.step(np.array([0.0, 0.0]))[2]


@pytest.mark.slow
def test_the_pipeline_runs_over_five_dimensions(tmp_path) -> None:  # type: ignore[no-untyped-def]
    pre = presets.toy(seed=1, system="dynamic5")
    cfg = replace(pre.barrier, max_rounds=0, trajectories=0)
    res = run_barrier(
        cfg,
        dynamic_linear_controller(),
        RunFolder(tmp_path / "run"),
        instance=pre.instance,
        show_progress=False,
        final_check=False,
        name="dynamic5-toy",
    )
    cand = load_candidate(res.data)
    assert cand.domain.dims == list(DYNAMIC.states) and cand.hidden is None
    assert cand.grid.cells == list(pre.instance.grid) and len(cand.grid.cells) == 5
    assert cand.barrier.inputs[-1].source == "r"
    (entry,) = res.rounds
    assert entry["boundary"] > 0 and len(entry["per_class"]) == 5
    assert "loop_check" not in entry  # the fully observed loop: interval quick checks


def test_rounds_with_a_wrong_signed_side_condition_rank_last() -> None:
    """With ``worst_signs`` a round where float B has the wrong sign in a prescribed-sign cell
    ranks after every round with fewer such cells, whatever its ε (the check rejects it); the
    ε-and-share order is kept among equals and when no round records the count."""
    from abfcert.learn.adversarial import _rank

    def entry(vv: float, wrong: list[int] | None = None) -> dict[str, object]:
        e: dict[str, object] = {"verdict_value": vv, "sign_failures": 10, "boundary": 100}
        return e if wrong is None else e | {"sign_wrong": wrong}

    rounds = [entry(0.2, [30, 10]), entry(0.9, [3, 0]), entry(0.5, [1, 2]), entry(0.1, [0, 7])]
    assert min(rounds, key=_rank) is rounds[2]
    assert sorted(rounds, key=_rank) == [rounds[2], rounds[1], rounds[3], rounds[0]]
    plain = [entry(0.4), entry(0.3), entry(0.6)]
    assert min(plain, key=_rank) is plain[1]
    assert _rank(plain[1]) == (0, 0.4)


def test_initial_surface_anchors_lie_on_the_initial_box_and_leave_the_other_data_alone() -> None:
    from abfcert.learn.adversarial import initial_surface_points, prepare_data

    lo, hi = np.array(DYNAMIC5.initial_lo), np.array(DYNAMIC5.initial_hi)
    x = initial_surface_points(DYNAMIC5, 500, seed=3)
    assert x.shape == (32 + 500, 5)
    at_end = (x == lo) | (x == hi)
    assert len({tuple(v) for v in x[:32]}) == 32 and at_end[:32].all()  # the 32 vertices
    assert ((x >= lo) & (x <= hi)).all()
    assert at_end.any(axis=1).all()  # on the surface, not inside
    assert (at_end[32:].sum(axis=1) == 1).any() and (at_end[32:].sum(axis=1) >= 3).any()
    assert np.array_equal(x, initial_surface_points(DYNAMIC5, 500, seed=3))
    assert not np.array_equal(x, initial_surface_points(DYNAMIC5, 500, seed=4))

    pre = presets.toy(seed=1, system="dynamic5")
    block = dynamic_linear_controller()
    base = prepare_data(pre.barrier, pre.instance, block, np.random.default_rng(0))
    cfg = replace(pre.barrier, initial_surface=100)
    more = prepare_data(cfg, pre.instance, block, np.random.default_rng(0))
    n = base[0].safe.shape[0]
    assert more[0].safe.shape[0] == n + 132
    assert np.array_equal(more[0].safe[:n], base[0].safe)  # the same draws, then the anchors
    assert np.array_equal(more[0].safe[n:], initial_surface_points(pre.instance, 100, seed=1))
    assert np.array_equal(more[0].unsafe, base[0].unsafe) and np.array_equal(more[1], base[1])
    assert more[2]["anchors_initial"] == pre.barrier.anchors + 132
    assert "initial_surface" in cfg.to_json() and "initial_surface" not in pre.barrier.to_json()


def test_initial_surface_rollouts_start_safe_rollouts_on_the_initial_box_corners() -> None:
    from abfcert.learn.adversarial import initial_surface_points, prepare_data

    pre = presets.toy(seed=1, system="dynamic5")
    block = dynamic_linear_controller()
    base = prepare_data(pre.barrier, pre.instance, block, np.random.default_rng(0))
    cfg = replace(pre.barrier, initial_surface_rollouts=40)
    more = prepare_data(cfg, pre.instance, block, np.random.default_rng(0))
    assert more[2]["rollouts"] == base[2]["rollouts"] + 32 + 40
    assert more[2]["pool"] > base[2]["pool"]
    # the starts are their own stream, not the anchors'
    starts = initial_surface_points(pre.instance, 40, seed=1, stream=0x5AF)
    assert not np.array_equal(starts[32:], initial_surface_points(pre.instance, 40, seed=1)[32:])

    # the safe data now reach the initial box's vertices (the rollouts' first states)
    def vertices_held(safe: np.ndarray) -> int:
        return int((np.abs(safe[:, None, :] - starts[None, :32]).max(axis=2) == 0).any(0).sum())

    assert vertices_held(more[0].safe) > vertices_held(base[0].safe) == 0
    key = "initial_surface_rollouts"
    assert key in cfg.to_json() and key not in pre.barrier.to_json()
    assert BarrierConfig.from_json(cfg.to_json()) == cfg


def test_initial_probe_finds_the_box_corners_where_b_is_low_and_feeds_the_initial_term() -> None:
    import torch

    from abfcert.learn.adversarial import (
        _probe_initial,
        _rank,
        initial_surface_points,
        prepare_data,
    )

    pre = presets.toy(seed=1, system="dynamic5")
    inst = pre.instance
    cfg = replace(pre.barrier, initial_weight=5.0, initial_margin=0.3, initial_probe=200)
    assert BarrierConfig.from_json(cfg.to_json()) == cfg
    for k in ("initial_weight", "initial_margin", "initial_probe"):
        assert k in cfg.to_json() and k not in pre.barrier.to_json()

    # the initial term's states are the initial anchors (uniform and surface), observed
    block = dynamic_linear_controller()
    ts = prepare_data(cfg, inst, block, np.random.default_rng(0))[0]
    assert ts.initial is not None and ts.initial.shape[0] == cfg.anchors
    assert prepare_data(pre.barrier, inst, block, np.random.default_rng(0))[0].initial is None

    class Tilted(torch.nn.Module):
        """B = 0.5 + d_e: lowest on the initial box's d_e = −1 face (−0.5 there)."""

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return 0.5 + x[..., 0]

    got, wrong = _probe_initial(Tilted(), inst, cfg, 0)
    pts = initial_surface_points(inst, 200, cfg.seed, 0x9B00)
    b = 0.5 + pts[:, 0]
    assert wrong == int((b < 0).sum()) >= 16  # 16 of the 32 vertices lie on d_e = −1
    assert got.shape[0] == int((b < 0.3).sum())
    assert np.all(np.diff(0.5 + got[:, 0]) >= 0)  # worst first
    assert not np.array_equal(got, _probe_initial(Tilted(), inst, cfg, 1)[0])  # fresh each round
    assert _rank({"verdict_value": 0.1, "boundary": 10, "initial_wrong": 3})[0] == 3


@pytest.mark.slow
def test_the_rounds_probe_the_initial_box_and_keep_what_they_find(tmp_path) -> None:  # type: ignore[no-untyped-def]
    pre = presets.toy(seed=1, system="dynamic5")
    cfg = replace(
        pre.barrier,
        max_rounds=1,
        patience=5,
        trajectories=0,
        initial_weight=5.0,
        initial_margin=0.5,
        initial_probe=300,
        unsafe_weight=5.0,
        unsafe_margin=0.5,
        unsafe_probe=300,
        face_weight=5.0,
        face_margin=0.5,
        face_probe=300,
    )
    run = RunFolder(tmp_path / "run")
    kw = {"instance": pre.instance, "show_progress": False, "final_check": False}
    res = run_barrier(cfg, dynamic_linear_controller(), run, **kw)  # type: ignore[arg-type]
    first = res.rounds[0]
    assert first["loss"]["initial"] >= 0 and 0 <= first["loss"]["initial_inside"] <= 1
    assert 0 <= first["initial_wrong"] <= 332 and "added_initial" in first
    grown = run.load_arrays("data_round_000.npz")["initial"]
    assert grown.shape[0] == cfg.anchors + first["added_initial"]
    assert run.load_arrays("data.npz")["initial"].shape[0] == cfg.anchors
    assert first["loss"]["unsafe_boxes"] >= 0 and 0 <= first["unsafe_wrong"] <= 300
    boxes = run.load_arrays("data_round_000.npz")["unsafe_boxes"]
    assert boxes.shape[0] == cfg.anchors + first["added_unsafe_boxes"]
    assert (np.abs(boxes[:, 0]) >= pre.instance.unsafe_d).all()
    faces = run.load_arrays("data_round_000.npz")["faces"]
    assert faces.shape[0] == cfg.anchors + first["added_faces"] and 0 <= first["face_wrong"] <= 300
    inst = pre.instance
    on_dd = ((faces == inst.lo) | (faces == inst.hi)).any(axis=1)
    assert on_dd.all() and first["loss"]["faces"] >= 0
    assert BarrierConfig.from_json(cfg.to_json()) == cfg and "face_probe" in cfg.to_json()
    assert "face_weight" not in pre.barrier.to_json()


def test_unsafe_probe_finds_the_inner_faces_where_b_is_high() -> None:
    import torch

    from abfcert.learn.adversarial import _probe_unsafe, _rank

    pre = presets.toy(seed=1, system="dynamic5")
    inst = pre.instance
    cfg = replace(pre.barrier, unsafe_weight=5.0, unsafe_margin=0.3, unsafe_probe=400)
    assert BarrierConfig.from_json(cfg.to_json()) == cfg
    for k in ("unsafe_weight", "unsafe_margin", "unsafe_probe"):
        assert k in cfg.to_json() and k not in pre.barrier.to_json()

    class Wide(torch.nn.Module):
        """B = 2.6 − |d_e|: ≥ 0 on the unsafe boxes' strips 2.5 ≤ |d_e| ≤ 2.6."""

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return 2.6 - x[..., 0].abs()

    got, wrong = _probe_unsafe(Wide(), inst, cfg, 0)
    b = 2.6 - np.abs(got[:, 0])
    assert (np.abs(got[:, 0]) >= inst.unsafe_d).all() and (b > -0.3).all()
    assert np.all(np.diff(b) <= 0)  # worst first
    on_face = np.abs(got[:, 0]) == inst.unsafe_d
    assert 150 <= on_face.sum() <= 250 and wrong >= on_face.sum()  # half on the inner faces
    assert (got[:, 0] > 0).any() and (got[:, 0] < 0).any()  # both boxes
    assert (
        _rank({"verdict_value": 0.1, "boundary": 10, "unsafe_wrong": 2, "initial_wrong": 1})[0] == 3
    )


def test_the_side_checks_climb_finds_a_cells_worst_float_point() -> None:
    import torch

    from abfcert.learn.sidecheck import _climb

    class Ridge(torch.nn.Module):
        """B = 1 − |x − c|² with c = (0.3, ..): its largest value in the cell is at c."""

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            c = torch.tensor([0.3, 0.7, 0.5, 0.2, 0.9], dtype=x.dtype)
            return 1.0 - ((x - c) ** 2).sum(-1)

    lo, hi = np.zeros((2, 5)), np.ones((2, 5))
    hi[1] = 0.1  # the second cell does not hold c: its worst point is its corner nearest c
    got = _climb(Ridge(), lo, hi, -1.0, 64)
    assert got.shape == (16, 5) and ((got >= lo[0]) & (got <= 1.0)).all()
    best = got[:8][np.argmax(1 - ((got[:8] - [0.3, 0.7, 0.5, 0.2, 0.9]) ** 2).sum(1))]
    assert np.abs(best - [0.3, 0.7, 0.5, 0.2, 0.9]).max() < 0.06
    assert np.allclose(got[8:], 0.1) and (got[8:] <= hi[1]).all()  # pinned to the corner
    # the initial box's sign: the smallest B, at a far corner
    low = _climb(Ridge(), lo[:1], np.ones((1, 5)), 1.0, 64)
    far = 1 - ((low - [0.3, 0.7, 0.5, 0.2, 0.9]) ** 2).sum(1)
    assert far.min() <= 1 - (0.7**2 + 0.7**2 + 0.5**2 + 0.8**2 + 0.9**2) + 1e-9


@pytest.mark.slow
def test_the_rounds_learn_from_the_checks_own_side_proofs(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from abfcert.learn.adversarial import _rank

    pre = presets.toy(seed=1, system="dynamic5")
    cfg = replace(
        pre.barrier,
        max_rounds=1,
        patience=5,
        trajectories=0,
        face_weight=5.0,
        face_margin=0.5,
        side_check=32,
    )
    run = RunFolder(tmp_path / "run")
    kw = {"instance": pre.instance, "show_progress": False, "final_check": False}
    res = run_barrier(cfg, dynamic_linear_controller(), run, **kw)  # type: ignore[arg-type]
    first = res.rounds[0]
    assert first["side_unproved"] == first["enclosure_unproved"] + first["separation_unproved"]
    assert 0 <= first["side_wrong"] <= first["side_unproved"] and first["side_seconds"] >= 0
    faces = run.load_arrays("data_round_000.npz")["faces"]
    assert faces.shape[0] == cfg.anchors + first["added_faces"]
    assert BarrierConfig.from_json(cfg.to_json()) == cfg and "side_check" in cfg.to_json()
    assert "side_check" not in pre.barrier.to_json()
    assert _rank({"verdict_value": 0.1, "boundary": 10, "side_unproved": 4})[0] == 4


def test_the_side_checks_float_screen_flags_the_cells_with_a_wrong_signed_point() -> None:
    from types import SimpleNamespace

    from abfcert.learn.sidecheck import float_wrong

    # B = x − 0.9 on [0, 1]²-cells: ≥ 0 only where x ≥ 0.9
    p = SimpleNamespace(barrier=SimpleNamespace(points=lambda x: x[:, 0] - 0.9))
    lo = np.array([[0.0, 0.0], [0.5, 0.0], [0.95, 0.0]])
    hi = np.array([[0.5, 1.0], [1.0, 1.0], [1.0, 1.0]])
    # where B must be < 0 (enclosure, unsafe boxes): the cells reaching past x = 0.9
    assert float_wrong(p, lo, hi, -1.0).tolist() == [False, True, True]
    # where B must be ≥ 0 (the initial box): the cells reaching below x = 0.9
    assert float_wrong(p, lo, hi, 1.0).tolist() == [True, True, False]
