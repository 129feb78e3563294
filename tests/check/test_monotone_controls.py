"""The affine Lie bound's monotone substitution (``Settings.monotone_controls``).

Where L_f B provably rises with a control over a leaf, its lower bound may be taken at the
controls of CROWN's lower linear bound of the network (the upper one where it falls), which
carry no relaxation gap. Checked on the shipped 5-D candidate: the lower bound still holds at
sampled points and never loosens; the signs the derivative program proves agree with finite
differences; substituting the wrong side is caught; models whose f is not smooth in u get no
derivative program; the setting is recorded, shown, refused without the affine bound and
honoured by ``verify --recheck``.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from builders import custom_candidate, layer, to_bytes
from click.testing import CliRunner
from test_lie_affine import _five_d, _leaves, _misses

from abfcert.check import lie_form
from abfcert.check.bounds import leaf_bounds, variable_boxes
from abfcert.check.problem import compile_candidate
from abfcert.cli.main import cli
from abfcert.schema import load_candidate
from abfcert.schema.certificate import SettingsRecord


def _bounds(shrink: float, seed: int, *, monotone: bool) -> tuple[np.ndarray, ...]:
    p = _five_d()
    lo, hi = _leaves(p, 256, shrink, seed=seed)
    v_lo, v_hi = variable_boxes(p, lo, hi)
    _, _, g_lo, g_hi = p.barrier.value_and_gradient_bounds(lo, hi)
    out = lie_form.lie_bounds(p, v_lo, v_hi, grad=(g_lo, g_hi) if monotone else None)
    assert out is not None
    return lo, hi, out[0], out[1]


@pytest.mark.parametrize("shrink", [1.0, 0.25, 0.0625])
def test_the_lower_bound_holds_and_only_tightens(shrink: float) -> None:
    p = _five_d()
    assert p.control_derivatives is not None
    lo, hi, m_lo, m_hi = _bounds(shrink, 3, monotone=True)
    _, _, a_lo, a_hi = _bounds(shrink, 3, monotone=False)
    assert _misses(p, lo, hi, (m_lo, m_hi)) == 0
    assert (m_lo >= a_lo).all() and np.array_equal(m_hi, a_hi)
    if shrink == 0.25:  # the policy's gap is a large part of the width there
        assert (m_lo > a_lo + 0.1).mean() > 0.3


def test_the_proved_signs_agree_with_finite_differences() -> None:
    p = _five_d()
    lo, hi = _leaves(p, 128, 0.25, seed=9)
    v_lo, v_hi = variable_boxes(p, lo, hi)
    _, _, g_lo, g_hi = p.barrier.value_and_gradient_bounds(lo, hi)
    rising, falling = lie_form.monotone_in_controls(
        p,
        v_lo,
        v_hi,
        (g_lo, g_hi),
        np.tile(p.control_lo, (128, 1)),
        np.tile(p.control_hi, (128, 1)),
    )
    assert rising.any() and falling.any() and not (rising & falling).any()
    rng = np.random.default_rng(2)
    dc = list(p.dim_columns)
    for _ in range(8):
        v = v_lo + (v_hi - v_lo) * rng.random(v_lo.shape)
        u = p.control_lo + (p.control_hi - p.control_lo) * rng.random((128, 2))
        for j in range(2):
            step = np.zeros(2)
            step[j] = 1e-6 * (p.control_hi[j] - p.control_lo[j])
            rate = (_lie_at(p, v, u + step, dc) - _lie_at(p, v, u - step, dc)) / (2 * step[j])
            tol = 1e-4 * (1 + np.abs(rate))
            assert (rate[rising[:, j]] >= -tol[rising[:, j]]).all()
            assert (rate[falling[:, j]] <= tol[falling[:, j]]).all()


def _lie_at(p: Any, v: np.ndarray, u: np.ndarray, dc: list[int]) -> np.ndarray:
    """Float L_f B at the points with the controls u (not the policy's)."""
    n_s = len(p.states)
    args = [v[:, i] for i in range(n_s)] + [u[:, j] for j in range(u.shape[1])]
    args += [v[:, c] for c in p.disturbance_columns]
    f = np.stack(p.f.evaluate_point(args), axis=1)[:, list(p.f_dims)]
    g = p.barrier.gradient_points(v[:, dc])
    return np.asarray((g * f).sum(axis=1))


def test_substituting_the_wrong_side_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    p = _five_d()
    real = lie_form.monotone_in_controls

    def swapped(*a: Any) -> tuple[np.ndarray, np.ndarray]:
        rising, falling = real(*a)
        return falling, rising

    monkeypatch.setattr(lie_form, "monotone_in_controls", swapped)
    lo, hi, m_lo, m_hi = _bounds(0.25, 3, monotone=True)
    assert _misses(p, lo, hi, (m_lo, m_hi)) > 0


def test_leaf_bounds_use_it_only_when_asked() -> None:
    p = _five_d()
    lo, hi = _leaves(p, 256, 0.25, seed=4)
    plain = leaf_bounds(p, lo, hi, lie="affine")
    mono = leaf_bounds(p, lo, hi, lie="affine", monotone=True)
    interval = leaf_bounds(p, lo, hi, monotone=True)  # no affine form: nothing to substitute
    assert (mono.lie_lo >= plain.lie_lo).all() and (mono.lie_lo > plain.lie_lo).any()
    assert np.array_equal(interval.lie_lo, leaf_bounds(p, lo, hi).lie_lo)
    some = leaf_bounds(p, lo, hi, lie="affine", enough=1e-9, monotone=True)
    assert np.array_equal(some.lie_lo > 1e-9, mono.lie_lo > 1e-9)  # the same decisions


def _toy(equation: str = "u") -> dict[str, Any]:
    """x' = u, y' = -y with u = relu(-x - y/4) - relu(x + y/4) (a ReLU policy CROWN relaxes
    on boxes across x + y/4 = 0) and a tanh bump barrier, positive near the origin."""
    bump = [[1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 1.0]]
    return custom_candidate(
        equations={"x": equation, "y": "-y"},
        states=["x", "y"],
        barrier={
            "inputs": [{"source": "x"}, {"source": "y"}],
            "layers": [
                layer(bump, [1.0, -1.0, 1.0, -1.0], "tanh"),
                layer([[1.0, -1.0, 1.0, -1.0]], [-2.2], "identity"),
            ],
        },
        domain=([-3.0, -3.0], [3.0, 3.0]),
        cells=[24, 24],
        unsafe=[{"dims": ["x"], "lo": [2.6], "hi": [3.0]}],
        initial=[{"dims": ["x", "y"], "lo": [-0.2, -0.2], "hi": [0.2, 0.2]}],
        controls=[{"name": "u", "lo": -4.0, "hi": 4.0}],
        controller={
            "kind": "mlp",
            "inputs": [{"source": "x"}, {"source": "y"}],
            "layers": [
                layer([[-1.0, -0.25], [1.0, 0.25]], [0.0, 0.0], "relu"),
                layer([[1.0, -1.0]], [0.0], "identity"),
            ],
            "controls": ["u"],
        },
    )


def test_a_model_not_smooth_in_the_controls_gets_no_derivatives() -> None:
    smooth = compile_candidate(load_candidate(to_bytes(_toy())))
    assert "control_derivatives" not in vars(smooth)  # built only when the option needs it
    assert smooth.control_derivatives is not None
    for eq in ("abs(u) - x", "max(u, 0) - x", "sqrt(u**2 + 1) - 2*x", "atan2(u, x + 4) - x"):
        p = compile_candidate(load_candidate(to_bytes(_toy(eq))))
        assert p.control_derivatives is None, eq


def test_it_is_recorded_shown_refused_alone_and_rechecks(tmp_path: Path) -> None:
    cand = tmp_path / "c.json"
    cand.write_bytes(to_bytes(_toy()))
    cert = tmp_path / "c.cert.json"
    runner = CliRunner()
    args = ["check", str(cand), "-o", str(cert), "--workers", "1", "--depth", "3"]
    args += ["--require", "estimated rejected"]  # the exit code says nothing of the verdict
    res = runner.invoke(cli, [*args, "--lie-bound", "affine", "--monotone-controls"])
    assert res.exit_code == 0, res.output
    assert "monotone controls yes" in res.output
    statement = json.loads(base64.b64decode(json.loads(cert.read_bytes())["payload"]))
    assert statement["predicate"]["settings"]["monotone_controls"] is True
    assert statement["predicate"]["verdict"]["evidence"] == "proved"
    res = runner.invoke(cli, ["verify", str(cert), "--candidate", str(cand), "--recheck"])
    assert res.exit_code == 0, res.output
    before = cert.read_bytes()
    res = runner.invoke(cli, [*args, "--monotone-controls"])
    assert res.exit_code == 2 and "--monotone-controls needs --lie-bound affine" in res.output
    assert res.output.count("\n") == 1 and cert.read_bytes() == before


def test_a_certificate_from_before_reads_as_off() -> None:
    fields = SettingsRecord.model_fields
    assert fields["monotone_controls"].default is False
    shipped = Path(__file__).resolve().parents[2] / "certificates" / "dynamic-5d"
    for cert in shipped.glob("*.cert.json"):
        statement = json.loads(base64.b64decode(json.loads(cert.read_bytes())["payload"]))
        record = SettingsRecord.model_validate(statement["predicate"]["settings"])
        assert record.monotone_controls is False
