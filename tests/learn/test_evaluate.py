"""``abfcert evaluate``: Wilson intervals, the escape bookkeeping on hand-made rollouts, a
known-answer escape count end to end, the JSON against its schema, figures, and hostile input
(one line, exit 2).

The known answer: B = v − 29 under a = −3 m/s², δ = −θ_e, from the initial set. In T = 0.1 s
|d_e| stays below 1 + 36·sin(0.25)·0.1 < 2.5 and |θ_e| below 0.25, so nothing stops early, and
a trajectory escapes iff v0 − 3T < 29."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from abfcert.cli.main import cli

pytestmark = pytest.mark.learn
ROOT = Path(__file__).resolve().parents[2]
KIN = ROOT / "certificates/kinematic/candidate.json"


def test_wilson_known_values() -> None:
    from abfcert.learn.evaluate import wilson

    r = wilson(5, 10)  # the textbook Wilson interval of 5/10: 0.2366–0.7634
    assert (r.ci_low, r.ci_high) == pytest.approx((0.23659, 0.76341), abs=1e-5)
    r = wilson(0, 10)  # upper end z²/(n + z²)
    assert r.ci_low == 0.0 and r.ci_high == pytest.approx(3.8414588 / 13.8414588, abs=1e-7)
    for n in (7, 1000, 12345):  # exactly 0 and 1 at the ends (the formula rounds to ±2e-19)
        assert wilson(0, n).ci_low == 0.0 and wilson(n, n).ci_high == 1.0


def _speed_barrier_candidate() -> dict:  # type: ignore[type-arg]
    doc = json.loads(KIN.read_text())
    doc["barrier"] = {
        "inputs": [{"source": s} for s in ("d_e", "theta_e", "v")],
        "layers": [{"weights": [[0.0, 0.0, 1.0]], "bias": [-29.0], "activation": "identity"}],
    }
    doc["controller"] = {"kind": "analytic", "laws": {"a": "-3", "delta": "-theta_e"}}
    doc["samples"] = {}
    return doc  # type: ignore[no-any-return]


def test_outcome_on_hand_made_rollouts() -> None:
    from abfcert.learn.evaluate import outcome, setup
    from abfcert.learn.rollouts import Rollouts
    from abfcert.schema import load_candidate

    s = setup(load_candidate(json.dumps(_speed_barrier_candidate()).encode()))
    x = np.zeros((3, 4, 3))
    x[..., 2] = 30.0
    x[2, 0, 2] = 28.0  # row 0: B < 0 at the last step
    x[1:, 1, 0] = 2.6  # row 1: unsafe at step 1 (rollout stops; B ≥ 0)
    x[2, 2, 1] = 1.2  # row 2: out of the domain at step 2
    alive = np.ones((3, 4), dtype=bool)
    alive[1:, 1] = False
    alive[2, 2] = False
    esc, uns, left = outcome(s, Rollouts(x, np.zeros((2, 4, 2)), np.zeros((2, 4)), alive))
    assert esc.tolist() == [True, False, True, False]
    assert uns.tolist() == [False, True, False, False]
    assert left.tolist() == [False, False, True, False]


def test_evaluate_known_escape_count_end_to_end(tmp_path: Path) -> None:
    from abfcert.learn.evaluate import initial_states, setup
    from abfcert.schema import load_candidate, validate
    from abfcert.schema.evaluation import Evaluation

    cand = tmp_path / "c.json"
    cand.write_text(json.dumps(_speed_barrier_candidate()))
    out, figs = tmp_path / "ev.json", tmp_path / "figs"
    n, T, seed = 40, 0.1, 4
    res = CliRunner().invoke(
        cli,
        [
            "evaluate", str(cand), "--controllers", "neural,mpc", "-n", str(n),
            "--seconds", str(T), "--seed", str(seed), "--track-seconds", "0.2", "--within", "initial",
            "-o", str(out), "--figures", str(figs), "--quiet",
        ],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    ev = validate(Evaluation, json.loads(out.read_text()), what="evaluation")
    x0 = initial_states(
        setup(load_candidate(cand.read_bytes())), n, np.random.default_rng(seed), within="initial"
    )
    assert np.all(x0[:, 2] >= 29.0)
    want = int(np.sum(x0[:, 2] - 3.0 * T < 29.0))  # v(t) = v0 − 3t exactly (RK4 of a constant)
    assert 0 < want < n
    neural = ev.controllers[0]
    for sc in neural.scenarios:
        assert sc.unsafe.count == 0 and sc.left_domain.count == 0
        assert sc.escaped.count == want
    assert [c.name for c in ev.controllers] == ["neural", "mpc"]
    mpc = ev.controllers[1]
    assert mpc.solve_times.calls > 0 and mpc.solve_times.failures == 0
    assert sorted(p.name for p in figs.iterdir()) == [
        "escape_rates.png",
        "tracking.png",
        "trajectories.png",
    ]


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--controllers", "neural,pid"], "unknown controller"),
        (["--controllers", "mpc,mpc"], "twice"),
        (["-n", "0"], "-n"),
    ],
)
def test_evaluate_hostile_arguments(tmp_path: Path, args: list[str], needle: str) -> None:
    out = tmp_path / "ev.json"
    res = CliRunner().invoke(cli, ["evaluate", str(KIN), *args, "-o", str(out), "--quiet"])
    assert res.exit_code == 2, res.output
    assert needle in res.output and len(res.output.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("which", ["not-json", "custom-system", "empty-barrier"])
def test_evaluate_hostile_candidates(tmp_path: Path, which: str) -> None:
    cand = tmp_path / "c.json"
    if which == "not-json":
        cand.write_bytes(b"{nope")
    elif which == "custom-system":
        doc = _speed_barrier_candidate()
        doc["system"]["model"] = "custom"
        doc["system"]["states"] = ["d_e", "theta_e", "w"]
        doc["system"]["equations"] = {"d_e": "w*sin(theta_e)", "theta_e": "delta", "w": "a"}
        doc["domain"]["dims"] = ["d_e", "theta_e", "w"]
        for i, name in enumerate(["d_e", "theta_e", "w"]):
            doc["barrier"]["inputs"][i]["source"] = name
        for box in doc["unsafe"] + doc["initial"]:
            box["dims"] = [{"v": "w"}.get(d, d) for d in box["dims"]]
        doc["controller"]["laws"]["delta"] = "-theta_e"
        cand.write_text(json.dumps(doc))
    else:  # B ≡ −1: no initial state can be drawn
        doc = _speed_barrier_candidate()
        doc["barrier"]["layers"][0] = {
            "weights": [[0.0, 0.0, 0.0]],
            "bias": [-1.0],
            "activation": "identity",
        }
        cand.write_text(json.dumps(doc))
    out = tmp_path / "ev.json"
    res = CliRunner().invoke(cli, ["evaluate", str(cand), "-n", "5", "-o", str(out), "--quiet"])
    assert res.exit_code == 2, res.output
    assert len(res.output.strip().splitlines()) == 1
    assert "Traceback" not in res.output
    assert not out.exists()


@pytest.mark.parametrize(
    ("shipped", "name"),
    [("kinematic/candidate.json", "kinematic"), ("dynamic/candidate.json", "dynamic")],
)
def test_the_instance_follows_the_barrier_dimensions(shipped: str, name: str) -> None:
    """The dynamic bicycle has two instances (the observed-error barrier and the full-state
    one of dynamic5): the candidate's barrier dimensions choose, not the model name alone."""
    from abfcert.learn.evaluate import instance_of
    from abfcert.schema import load_candidate

    path = Path(__file__).resolve().parents[2] / "certificates" / shipped
    assert instance_of(load_candidate(path.read_bytes())).name == name


def test_drawn_samples_show_the_escapes_first() -> None:
    """The report's trajectory panels should show what the escape bars count: escaped runs
    first (up to half of the samples), then the first of the others, in run order."""
    from abfcert.learn.evaluate import samples
    from abfcert.learn.instance import KINEMATIC
    from abfcert.learn.rollouts import Rollouts

    t, n = 5, 12
    r = Rollouts(
        states=np.random.default_rng(0).normal(size=(t + 1, n, 3)),
        actions=np.zeros((t, n, 2)),
        kappa=np.zeros((t, n)),
        alive=np.ones((t + 1, n), dtype=bool),
    )
    escaped = np.zeros(n, dtype=bool)
    escaped[[3, 7, 9, 10, 11]] = True
    got = samples(KINEMATIC, r, escaped, "worst", 6)
    assert [s.escaped for s in got].count(True) == 3  # half of 6
    assert [s.points[0] for s in got] == [r.states[0, j].tolist() for j in (0, 1, 2, 3, 7, 9)]
    assert all(not s.escaped for s in samples(KINEMATIC, r, np.zeros(n, dtype=bool), "worst", 4))
