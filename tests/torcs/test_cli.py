"""The `abfcert torcs` commands: summaries, one-line errors, idempotent setup."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from abfcert.torcs.cli import torcs
from abfcert.torcs.observe import OBSERVATION
from abfcert.torcs.paths import layout
from abfcert.torcs.policy import MlpPolicy, save


def p_controller(path: Path) -> Path:
    n = len(OBSERVATION)
    w = np.zeros((2, n))
    w[0, 0], w[0, 1], w[0, 5] = -0.4, -0.8, 0.3
    w[1, 2] = -1.0  # accelerate below 20 m/s, brake above
    save(
        MlpPolicy(
            tuple(s for s, _, _ in OBSERVATION),
            np.array([o for _, o, _ in OBSERVATION]),
            np.array([c for _, _, c in OBSERVATION]),
            (w,),
            (np.zeros(2),),
            ("identity",),
            np.array([-1.0, -1.0]),
            np.array([1.0, 1.0]),
            ("steer", "accel"),
        ),
        path,
    )
    return path


def test_bad_policy_file_is_one_line_exit_2(tmp_path: Path) -> None:
    (tmp_path / "p.json").write_text('{"kind": "mlp", "inputs": []}')
    result = CliRunner().invoke(torcs, ["drive", "--policy", str(tmp_path / "p.json")])
    assert result.exit_code == 2
    assert result.output.strip().count("\n") == 0 and result.output.startswith("error: ")


def test_answer_needs_recorded_data_in_grid_mode(tmp_path: Path) -> None:
    q = {
        "schema_version": "abfcert/queries/v1",
        "candidate_sha256": "c" * 64,
        "system": "torcs",
        "states": ["d_e"],
        "dt": 0.02,
        "points": [[0.0]],
    }
    (tmp_path / "q.json").write_text(json.dumps(q))
    result = CliRunner().invoke(
        torcs,
        [
            "answer",
            str(tmp_path / "q.json"),
            "--policy",
            str(p_controller(tmp_path / "p.json")),
            "-o",
            str(tmp_path / "t.json"),
        ],
    )
    assert result.exit_code == 2 and "--recorded" in result.output


@pytest.mark.torcs
def test_doctor_reports_everything_present() -> None:
    result = CliRunner().invoke(torcs, ["doctor"])
    assert result.exit_code == 0, result.output
    assert "all required parts present" in result.output
    assert "in-process reset on" in result.output


@pytest.mark.torcs
def test_setup_again_changes_nothing() -> None:
    robot = layout().robot_so
    before = robot.stat().st_mtime_ns
    result = CliRunner().invoke(torcs, ["setup", "--no-apt", "--no-smoke"])
    assert result.exit_code == 0, result.output
    assert "robot up to date" in result.output and "headers of torcs" in result.output
    assert "private TORCS directory up to date" in result.output
    assert robot.stat().st_mtime_ns == before


@pytest.mark.torcs
def test_drive_prints_lap_statistics(tmp_path: Path) -> None:
    out = tmp_path / "laps.json"
    result = CliRunner().invoke(
        torcs,
        [
            "drive",
            "--policy",
            str(p_controller(tmp_path / "p.json")),
            "--laps",
            "1",
            "--json",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    stats = json.loads(out.read_text())
    assert stats["laps_attempted"] == 1 and "mean_abs_d_e_m" in stats
    assert "laps " in result.output


@pytest.mark.parametrize(
    ("starts", "mode", "episode"), [("grid", "grid", 3000), ("recovery", "state", 500)]
)
def test_train_starts_pick_the_reset_mode(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, starts: str, mode: str, episode: int
) -> None:
    import abfcert.torcs.train as train_module

    seen = {}

    def fake_train(cfg, out, *, say, log_path):  # type: ignore[no-untyped-def]
        seen["cfg"] = cfg
        return None, {"best_step": 0}

    monkeypatch.setattr(train_module, "train", fake_train)
    args = ["train", "-o", str(tmp_path / "p.json"), "--steps", "7", "--seed", "3"]
    result = CliRunner().invoke(torcs, [*args, "--starts", starts])
    assert result.exit_code == 0, result.output
    cfg = seen["cfg"]
    assert (cfg.reset_mode, cfg.max_steps, cfg.steps, cfg.seed) == (mode, episode, 7, 3)
