"""The MPC as an external controller: its block records a configuration that rebuilds the
same controller, the driver applies its actions, and the barrier pipeline runs on it in the
sampled mode end to end (toy sizes)."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from abfcert.cli.main import cli
from abfcert.errors import InputError
from abfcert.learn.instance import DYNAMIC, KINEMATIC
from abfcert.learn.mpc import MPC, MPCConfig, config_from_parameters, config_parameters, mpc_block

pytestmark = pytest.mark.learn
ROOT = Path(__file__).resolve().parents[2]


def test_the_block_rebuilds_the_same_controller() -> None:
    from abfcert.learn.policy import controller

    cfg = MPCConfig(horizon=12, dt=0.04, q=(2.0, 1.0, 0.3), r=(0.2, 0.7), use_kappa=False)
    assert config_from_parameters(config_parameters(cfg)) == MPCConfig(
        horizon=12, dt=0.04, q=(2.0, 1.0, 0.3, 0.0, 0.0), r=(0.2, 0.7), use_kappa=False
    )
    block = mpc_block(DYNAMIC, cfg)
    assert block["kind"] == "external" and block["reads"] == list(DYNAMIC.states)
    pol = controller(block, DYNAMIC)
    x = np.array([[0.5, 0.1, 10.5, 0.2, -0.05], [-2.0, 0.6, 9.0, -0.5, 0.2]])
    k = np.array([0.01, -0.02])
    np.testing.assert_array_equal(pol(x, k), MPC(DYNAMIC, cfg)(x, k))
    assert pol(x[:0], k[:0]).shape == (0, 2)  # a round may add no state


@pytest.mark.parametrize(
    ("change", "message"),
    [({"horizon": 2.5}, "integer"), ({"dt": 0.0}, "> 0"), ({"use_kappa": 0.5}, "use_kappa")],
)
def test_bad_parameters_are_refused(change: dict[str, float], message: str) -> None:
    from abfcert.learn.policy import external_controller

    block = mpc_block(KINEMATIC, MPCConfig())
    block["parameters"] |= change
    with pytest.raises(InputError, match=message):
        external_controller(block, KINEMATIC)
    del block["parameters"]["eps"]
    with pytest.raises(InputError, match="missing"):
        external_controller(block, KINEMATIC)


def _kinematic_mpc_candidate(tmp_path: Path) -> Path:
    from abfcert.learn import candidate as cbuild
    from abfcert.learn.presets import KINEMATIC_SAMPLED

    shipped = json.loads((ROOT / "certificates/kinematic/candidate.json").read_text())
    cand = cbuild.build(
        KINEMATIC,
        mpc_block(KINEMATIC, MPCConfig(horizon=10)),
        shipped["barrier"],
        name="kinematic-mpc-test",
        sampled_constants=dict(KINEMATIC_SAMPLED),
    )
    path = tmp_path / "mpc.candidate.json"
    path.write_bytes(cbuild.to_bytes(cand))
    return path


def test_the_driver_applies_the_mpc_s_actions(tmp_path: Path) -> None:
    """``abfcert drive`` on an mpc candidate: every next state is the kinematic flow under the
    MPC's action at the query (checked to first order over the 0.5 ms step, against a freshly
    built MPC and the model written out here)."""
    from abfcert.schema import sha256_hex

    cand = _kinematic_mpc_candidate(tmp_path)
    rng = np.random.default_rng(3)
    x = rng.uniform([-2.5, -0.8, 25.0], [2.5, 0.8, 35.0], (6, 3))
    kappa = rng.uniform(-0.02, 0.02, (6, 1))
    q = tmp_path / "q.json"
    q.write_text(
        json.dumps(
            {
                "candidate_sha256": sha256_hex(cand.read_bytes()),
                "system": "kinematic_bicycle",
                "states": ["d_e", "theta_e", "v"],
                "disturbances": ["kappa"],
                "dt": 0.0005,
                "points": x.tolist(),
                "disturbance_values": kappa.tolist(),
            }
        )
    )
    out = tmp_path / "t.json"
    r = CliRunner().invoke(cli, ["drive", str(q), "--candidate", str(cand), "-o", str(out)])
    assert r.exit_code == 0, r.output
    ts = json.loads(out.read_text())
    assert "controller: abfcert MPC" in ts["source"]
    u = MPC(KINEMATIC, MPCConfig(horizon=10))(x, kappa[:, 0])
    d, th, v = x.T
    k, a, delta = kappa[:, 0], u[:, 0], u[:, 1]
    f = np.stack(
        [v * np.sin(th), v * np.tan(delta) / 2.9 - k * v * np.cos(th) / (1 - k * d), a], axis=1
    )
    fd = (np.array(ts["next_state"]) - x) / 0.0005
    np.testing.assert_allclose(fd, f, rtol=0, atol=0.1)  # |ẍ| ≤ 275: ½·275·0.5 ms ≈ 0.07


def test_the_pipeline_runs_on_an_mpc_in_the_sampled_mode(tmp_path: Path) -> None:
    """Toy sizes: train mpc → train barrier (sampled rounds, sampled final estimate) → the
    candidate checks in its declared (sampled) mode from abfcert drive's answers, with the
    decisions the pipeline's own final estimate reported."""
    runner = CliRunner()
    pol, cand = tmp_path / "mpc.json", tmp_path / "cand.json"
    r = runner.invoke(
        cli, ["train", "mpc", "--system", "kinematic", "--horizon", "10", "-o", str(pol)]
    )
    assert r.exit_code == 0, r.output
    r = runner.invoke(
        cli,
        ["train", "barrier", "--system", "kinematic", "--policy", str(pol), "-o", str(cand),
         "--run-dir", str(tmp_path / "run"), "--toy", "--rounds", "0", "--workers", "1"],
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    c = json.loads(cand.read_text())
    assert c["controller"]["kind"] == "external" and c["mode"]["kind"] == "sampled"
    assert "external controller mpc" in c["claims"]["notes"]
    q, t, cert = tmp_path / "q.json", tmp_path / "t.json", tmp_path / "cert.json"
    assert runner.invoke(cli, ["check", str(cand), "--emit-queries", str(q)]).exit_code == 0
    r = runner.invoke(
        cli, ["drive", str(q), "--candidate", str(cand), "-o", str(t), "--substeps", "2"]
    )
    assert r.exit_code == 0, r.output
    r = runner.invoke(
        cli, ["check", str(cand), "--transitions", str(t), "-o", str(cert), "--quiet"]
    )
    assert r.exit_code in (0, 1), r.output
    pred = json.loads(base64.b64decode(json.loads(cert.read_text())["payload"]))["predicate"]
    assert pred["settings"]["mode"] == "sampled" and pred["verdict"]["evidence"] == "estimated"
    assert pred["epsilon"]["verdict_value"] == c["claims"]["epsilon"]


def test_drive_without_the_solver_stack_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Without the learn extra's solver stack (scipy here) ``abfcert drive`` on an mpc
    candidate says which extra it needs (exit 2), never an internal error."""
    import sys

    cand = _kinematic_mpc_candidate(tmp_path)
    q = tmp_path / "q.json"
    assert CliRunner().invoke(cli, ["check", str(cand), "--emit-queries", str(q)]).exit_code == 0
    monkeypatch.setitem(sys.modules, "scipy", None)  # `import scipy` raises ImportError
    monkeypatch.delitem(sys.modules, "abfcert.learn.mpc", raising=False)
    monkeypatch.delitem(sys.modules, "abfcert.learn.mpc_driver", raising=False)
    r = CliRunner().invoke(
        cli, ["drive", str(q), "--candidate", str(cand), "-o", str(tmp_path / "t.json")]
    )
    assert r.exit_code == 2, r.output
    assert "needs the learn extra" in r.output and not (tmp_path / "t.json").exists()


def test_the_solver_call_cannot_print_into_the_cli_output(
    capfd: pytest.CaptureFixture[str],
) -> None:
    """OSQP's C code writes to descriptor 1 regardless of ``verbose``; the solver call is
    silenced there, and only there."""
    import os

    from abfcert.learn.mpc import _c_stdout_silenced

    print("before", flush=True)
    with _c_stdout_silenced():
        os.write(1, b"from C\n")
    os.write(1, b"after\n")
    assert capfd.readouterr().out == "before\nafter\n"
