"""Soundness: no state the monitor rates "safe for k steps" reaches danger within k steps.

Planted leaky systems (:mod:`tests.monitor.systems`), their real certificates and monitors;
≥ 10,000 simulated trajectories each, under random, constant-corner and adversarial
disturbances; every sampled state's promise is checked against every simulated point of the
path. The mutation tests shrink the one-period enclosure and require the same replay to catch
the monitor over-promising — so the soundness test can fail. (They run on monitors with little
slack: with coarser sub-cells, propagation's rounding to whole sub-cells can absorb a shrink.)
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import abfcert.monitor.reach as reach_module
from abfcert.monitor import Monitor
from abfcert.monitor.enclosure import Step, one_step
from tests.monitor.conftest import Built, build
from tests.monitor.replay import campaign

N_TRAJ = 4000  # per disturbance kind: 12,000 per system
PERIODS = 24


@pytest.mark.parametrize("name", ["drift", "drift_tight", "leaky"])
def test_no_reading_over_promises(name: str, request: pytest.FixtureRequest) -> None:
    built: Built = request.getfixturevalue(name)
    mon = built.open()
    runs = campaign(mon, built.candidate, N_TRAJ, PERIODS, seed=1)
    total = sum(r.trajectories for r in runs)
    assert total >= 10_000
    assert sum(r.violations for r in runs) == 0, runs
    # not vacuous: many promises were checked, and many trajectories did reach danger
    assert sum(r.readings for r in runs) > 10 * total
    assert sum(r.reached_danger for r in runs) > total // 4


def _shrunk(*args: Any, **kw: Any) -> Step:
    """The proved tube and endpoint shrunk to half their width about their centres."""
    s = one_step(*args, **kw)

    def shrink(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        mid, rad = 0.5 * (lo + hi), 0.25 * (hi - lo)
        return np.where(s.ok[:, None], mid - rad, lo), np.where(s.ok[:, None], mid + rad, hi)

    t_lo, t_hi = shrink(s.tube_lo, s.tube_hi)
    e_lo, e_hi = shrink(s.end_lo, s.end_hi)
    return Step(t_lo, t_hi, e_lo, e_hi, s.ok)


def _half_motion(*args: Any, **kw: Any) -> Step:
    """Each side of the tube and the endpoint half as far from the start box as proved (as if
    the period were half as long)."""
    s = one_step(*args, **kw)
    x_lo, x_hi = args[3], args[4]

    def halve(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return 0.5 * (x_lo + lo), 0.5 * (x_hi + hi)

    t_lo, t_hi = halve(s.tube_lo, s.tube_hi)
    e_lo, e_hi = halve(s.end_lo, s.end_hi)
    return Step(t_lo, t_hi, e_lo, e_hi, s.ok)


def _motionless(*args: Any, **kw: Any) -> Step:
    s = one_step(*args, **kw)
    x_lo, x_hi = args[3], args[4]
    return Step(x_lo.copy(), x_hi.copy(), x_lo.copy(), x_hi.copy(), s.ok)


@pytest.mark.parametrize("name", ["drift_tight", "leaky"])
@pytest.mark.parametrize("mutation", ["shrunk", "half the motion", "no motion"])
def test_a_shrunk_enclosure_is_caught(
    name: str, mutation: str, request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch
) -> None:
    built: Built = request.getfixturevalue(name)
    fake = {"shrunk": _shrunk, "half the motion": _half_motion, "no motion": _motionless}[mutation]
    monkeypatch.setattr(reach_module, "one_step", fake)
    envelope = build(
        built.candidate, built.certificate, built.key, dt=0.05, **(built.settings or {})
    )
    mon = Monitor.from_bytes(envelope, [built.key.public_key()])
    runs = campaign(mon, built.candidate, N_TRAJ, PERIODS, seed=1)
    assert sum(r.violations for r in runs) > 0
