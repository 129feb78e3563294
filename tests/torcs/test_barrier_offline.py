"""The TORCS row's pipeline on a synthetic recording (no TORCS needed)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from abfcert.learn.adversarial import run_barrier
from abfcert.learn.instance import TORCS
from abfcert.learn.presets import torcs_barrier
from abfcert.learn.runfolder import RunFolder
from abfcert.schema.transitions import QuerySet
from abfcert.torcs.barrier import (
    RowConfig,
    TorcsSource,
    at_step,
    closed_loop_rows,
    initial_box,
    safe_rows,
    steps_since_burst,
    synthesis_rows,
    torcs_instance,
)
from abfcert.torcs.driver import answer_local
from abfcert.torcs.perturbed import NOISE, POLICY, TRANSIENT, PerturbConfig, Recording, schedule

POLICY_JSON = Path(__file__).resolve().parents[2] / "certificates" / "torcs" / "policy.json"


def flow(x: np.ndarray) -> np.ndarray:
    """A stable closed loop in (d_e, θ_e): ḋ = 20 θ, θ̇ = r = −0.2 d − 2 θ (v_x = 20)."""
    f = np.zeros_like(x)
    f[:, 0] = 20.0 * x[:, 1]
    f[:, 1] = -0.2 * x[:, 0] - 2.0 * x[:, 1]
    return f


def synthetic(runs: int = 6, steps: int = 300, seed: int = 0) -> Recording:
    """Runs of the linear loop from spread starts; the first 40 steps of each are the
    'transient' from a start near the centre line, then a kick ('noise'), then the policy."""
    rng = np.random.default_rng(seed)
    xs, ws, ys, run, phase, fine = [], [], [], [], [], []
    for e in range(runs):
        x = np.array([[rng.uniform(-0.05, 0.05), rng.uniform(-0.01, 0.01), 20.0, 0.0, 0.0]])
        for t in range(steps):
            ph = TRANSIENT if t < 40 else NOISE if t < 50 else POLICY
            f = flow(x)
            if ph == NOISE:
                f[:, 1] += rng.uniform(-1.0, 1.0)  # the kick is not the loop's flow
            y = x + 0.02 * f
            y[:, 4] = -0.2 * y[:, 0] - 2.0 * y[:, 1]
            y1 = x + 0.002 * f  # after one physics step of the ten
            y1[:, 4] = -0.2 * y1[:, 0] - 2.0 * y1[:, 1]
            fine.append(y1[0])
            xs.append(x[0])
            ws.append(rng.uniform(-0.005, 0.0167, size=3))
            ys.append(y[0])
            run.append(e)
            phase.append(ph)
            x = y
    return Recording(
        np.array(xs), np.array(ws), np.array(ys), np.array(run), np.array(phase, np.int8), len(xs),
        [], np.array(fine),
    )  # fmt: skip


def test_schedule_and_segments() -> None:
    cfg = PerturbConfig(steps=400, transient=100, burst=(10, 10), recover=90)
    ph = schedule(np.random.default_rng(0), cfg)
    assert (ph[:100] == TRANSIENT).all()
    assert (ph[100:110] == NOISE).all() and (ph[110:200] == POLICY).all()
    assert (ph[200:210] == NOISE).all() and (ph[300:310] == NOISE).all()
    rec = synthetic(runs=2, steps=120)
    segs = rec.segments()
    assert len(segs) == 2 and all(s.size == 70 for s in segs)
    assert (rec.phase[np.concatenate(segs)] == POLICY).all()
    # the recorded transitions of the loop leave the noisy steps out
    ts = rec.transitions("test")
    assert len(ts.state) == int((rec.phase != NOISE).sum())


def test_initial_box_is_the_lap_hull_widened() -> None:
    rec = synthetic()
    lo, hi = initial_box(rec, TORCS, skip=10, widen=0.5)
    lap = (rec.phase == TRANSIENT) & (np.arange(rec.run.size) % 300 >= 10)
    obs = rec.state[lap][:, :2]
    spread = obs.max(0) - obs.min(0)
    np.testing.assert_allclose(lo, obs.min(0) - 0.5 * spread)
    np.testing.assert_allclose(hi, obs.max(0) + 0.5 * spread)
    assert not closed_loop_rows(rec, 10)[rec.phase == NOISE].any()


def test_settled_rows_leave_out_the_steps_after_each_burst() -> None:
    rec = synthetic(runs=2, steps=120)  # per run: 40 transient, 10 noisy, 70 policy steps
    since = steps_since_burst(rec)
    one = since[:120]
    assert (one[:40] > 10**9).all() and (one[40:50] == 0).all()
    assert one[50:].tolist() == list(range(70))
    loop = closed_loop_rows(rec, 10)
    pool = synthesis_rows(rec, 10, settle=15)
    assert (pool <= loop).all() and int(loop.sum() - pool.sum()) == 2 * 15
    assert not pool[since < 15].any() and pool[(since >= 15) & loop].all()
    assert int(safe_rows(rec, 10, settle=30).sum()) == int(safe_rows(rec, 10).sum()) - 2 * 30
    # settle = 0 is the previous behaviour
    assert (synthesis_rows(rec, 10, 0) == loop).all()


def test_a_source_refuses_a_recording_of_another_step() -> None:
    rec = synthetic(runs=2, steps=120)
    row = RowConfig(transient_skip=10, fine=False)
    inst = torcs_instance(rec, row)
    with pytest.raises(ValueError, match="not the recording's"):
        TorcsSource(inst, rec.fine(), rec, row, {})


def test_run_row_refuses_constants_of_another_step(tmp_path: Path) -> None:
    from abfcert.torcs import perturbed
    from abfcert.torcs.barrier import run_row

    rec = synthetic(runs=2, steps=120)
    perturbed.save(rec, str(tmp_path / "d.npz"))
    perturbed.save(rec, str(tmp_path / "d-holdout.npz"))
    with pytest.raises(ValueError, match="torcs_barrier"):
        run_row(
            {}, torcs_barrier(0, toy=True, fine=False), RowConfig(transient_skip=10),
            tmp_path / "run", data=tmp_path / "d.npz", say=lambda _: None,
        )  # fmt: skip


def test_torcs_instance_sets() -> None:
    assert TORCS.unsafe_d == pytest.approx(7.5 - 0.97)
    assert TORCS.domain_hi == (7.25, 1.0) and TORCS.grid == (150, 150)
    assert TORCS.hidden == ("v_x", "v_y", "r")
    block = TORCS.system_block()
    assert block["model"] == "custom" and [c["name"] for c in block["controls"]] == [
        "steer",
        "accel",
    ]
    assert [d["name"] for d in block["disturbances"]] == ["kappa", "kappa_10", "kappa_20"]
    assert "steer_lock*steer" in block["equations"]["v_y"] and "delta" not in str(block)


def test_local_answers_recover_an_affine_flow() -> None:
    """On data whose velocity is affine in the state, the local fit is exact at any query
    (the nearest-record answer is not: it returns the record's own velocity)."""
    rng = np.random.default_rng(1)
    x0 = rng.uniform([-1, -0.2, 18, -0.5, -0.3], [1, 0.2, 22, 0.5, 0.3], size=(2000, 5))
    a = rng.normal(size=(5, 5))
    x1 = x0 + 0.02 * (x0 @ a.T + 1.0)
    rec = Recording(x0, np.zeros((2000, 3)), x1, np.zeros(2000, np.int64), np.zeros(2000, np.int8))
    ts = rec.transitions("affine")
    q = rng.uniform([-0.5, -0.1, 19, -0.2, -0.1], [0.5, 0.1, 21, 0.2, 0.1], size=(50, 5))
    qs = QuerySet(
        candidate_sha256="0" * 64,
        system="torcs",
        states=list(ts.states),
        disturbances=["kappa"],
        dt=0.02,
        points=q.tolist(),
        disturbance_values=np.zeros((50, 1)).tolist(),
    )
    out = answer_local(qs, ts, k=24)
    f = (np.array(out.next_state) - np.array(out.state)) / 0.02
    np.testing.assert_allclose(np.array(out.state), q)
    np.testing.assert_allclose(f, q @ a.T + 1.0, rtol=1e-3, atol=1e-2)  # the ridge biases slightly
    assert out.exact is False and out.query == list(range(50))


def test_grid_successors_apply_the_nearest_recorded_displacement() -> None:
    rec = synthetic()
    row = RowConfig(transient_skip=10)
    inst = torcs_instance(rec, row)
    src = TorcsSource(inst, rec, rec, row, json.loads(POLICY_JSON.read_text()))
    full = src.synth.full(np.array([[0.3, 0.01], [-0.2, -0.02]]))
    succ = src.successors(full, None)
    idx = src.synth.nearest(full[:, :2])
    move = src.x1[idx, :2] - src.x0[idx, :2]
    np.testing.assert_allclose(succ[:, 0], full[:, :2] + move)


@pytest.mark.parametrize("fine", [True, False])
def test_pipeline_on_a_synthetic_recording(tmp_path: Path, fine: bool) -> None:
    """The barrier loop with the recording as its source, at toy size: the candidate carries
    the TORCS instance, its sampled constants and the recorded full states, and the final
    estimate answers every query from the recorded data, over 2 ms or 20 ms."""
    row = RowConfig(transient_skip=10, mode="local", per_bin=4, settle=0, safe_settle=0, fine=fine)
    rec = at_step(synthetic(), row)
    inst = replace(torcs_instance(rec, row), grid=(30, 30))
    block = json.loads(POLICY_JSON.read_text())
    src = TorcsSource(inst, rec, at_step(synthetic(seed=1), row), row, block, tmp_path / "t.json")
    cfg = replace(torcs_barrier(0, toy=True, fine=fine), max_rounds=1)
    res = run_barrier(
        cfg, block, RunFolder(tmp_path / "run"), instance=inst, show_progress=False, source=src
    )
    cand = res.candidate
    step = 0.002 if fine else 0.02
    assert cand["system"]["model"] == "custom" and cand["mode"]["sampled"]["dt"] == step
    assert json.loads((tmp_path / "t.json").read_text())["dt"] == step
    assert cand["hidden"]["dims"] == ["v_x", "v_y", "r"]
    assert len(cand["samples"]["trajectories"]) > 0
    p = res.final_sampled.predicate
    assert p.sampled.cells_without_data == 0
    assert p.counts.boundary > 0 and p.counts.certified > 0
    assert cand["claims"]["certified_percent"] == pytest.approx(
        100.0 * (1.0 - p.epsilon.verdict_value)
    )
    assert (tmp_path / "t.json").is_file()


def test_simulator_exits_are_located_and_matched_to_cells() -> None:
    """A recovery leaving {B ≥ 0} (B = tanh(0.5 − d) + tanh(0.5 + d) − 0.5 here, zero at
    some d₀ ≈ 1) is an exit at d₀, matched to the cell there; whether it counts as through a
    certified cell follows the status array."""
    from abfcert.check.grid import Grid
    from abfcert.check.status import CERTIFIED, UNDECIDED
    from abfcert.torcs.rowcheck import cell_of, simulator_exits

    rec = synthetic(runs=3)
    rec.state[:, 0] = 0.1
    rec.state[rec.run == 0, 0] = np.linspace(0.0, 2.0, int((rec.run == 0).sum()))
    rec.next_state[:, 0] = rec.state[:, 0]
    barrier = {
        "inputs": [
            {"source": "d_e", "offset": 0.0, "scale": 1.0},
            {"source": "theta_e", "offset": 0.0, "scale": 1.0},
        ],
        "layers": [
            {"weights": [[1.0, 0.0], [-1.0, 0.0]], "bias": [-0.5, -0.5], "activation": "tanh"},
            {"weights": [[-1.0, -1.0]], "bias": [-0.5], "activation": "identity"},
        ],
    }
    cand = {
        "domain": {"lo": [-7.25, -1.0], "hi": [7.25, 1.0]},
        "grid": {"cells": [150, 150]},
        "barrier": barrier,
    }
    grid = Grid.build([-7.25, -1.0], [7.25, 1.0], [150, 150])
    status = np.full(grid.n_cells, UNDECIDED, dtype=np.int8)
    out = simulator_exits(cand, status, rec, TORCS)
    assert out["started_inside"] == out["recoveries"] == 3
    assert out["exits"] == 1 and out["exits_through_uncertified_cells"] == 1
    point = np.array(out["crossings"][0]["point"])
    d = np.linspace(0.0, 2.0, 200001)
    d0 = d[np.argmin(np.abs(np.tanh(0.5 - d) + np.tanh(0.5 + d) - 0.5))]
    assert abs(point[0] - d0) < 2e-3  # linear interpolation over a 6.7 mm step
    status[cell_of(grid, point[None, :])] = CERTIFIED
    assert simulator_exits(cand, status, rec, TORCS)["exits_through_certified_cells"] == 1


def test_answer_cli_local_mode(tmp_path: Path) -> None:
    """``answer --mode local`` answers every query at the query itself from recorded data;
    without ``--recorded`` it is a one-line error, exit 2."""
    from click.testing import CliRunner

    from abfcert.torcs.cli import torcs

    rec = synthetic()
    ts = rec.transitions("synthetic")
    (tmp_path / "rec.json").write_text(ts.model_dump_json())
    q = QuerySet(
        candidate_sha256="0" * 64,
        system="torcs",
        states=list(ts.states),
        disturbances=["kappa", "kappa_10", "kappa_20"],
        dt=0.02,
        points=ts.state[:7],
        disturbance_values=[[0.0, 0.0, 0.0]] * 7,
    )
    (tmp_path / "q.json").write_text(q.model_dump_json())
    args = ["answer", str(tmp_path / "q.json"), "--mode", "local", "-o", str(tmp_path / "t.json")]
    missing = CliRunner().invoke(torcs, args)
    assert missing.exit_code == 2 and "give --recorded" in missing.output
    assert not (tmp_path / "t.json").exists()
    ok = CliRunner().invoke(torcs, [*args, "--recorded", str(tmp_path / "rec.json")])
    assert ok.exit_code == 0, ok.output
    out = json.loads((tmp_path / "t.json").read_text())
    assert out["exact"] is False and out["state"] == ts.state[:7] and out["query"] == list(range(7))
