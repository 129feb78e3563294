"""Hidden states: the enclosure ranges over H, and the monitor records whether the
certificate proved they stay there (its claim says "assumed" when not)."""

from __future__ import annotations

import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from abfcert.monitor import Monitor
from tests.builders import to_bytes
from tests.check.cases import controller_reads_hidden, hidden_case
from tests.monitor.conftest import build, certify


@pytest.mark.parametrize(
    ("make", "proved"),
    [(lambda: hidden_case("-h"), True), (lambda: hidden_case("-h + 2"), False)],
)
def test_the_hidden_assumption_is_recorded(make, proved: bool) -> None:  # type: ignore[no-untyped-def]
    key = Ed25519PrivateKey.generate()
    cand = to_bytes(make())
    mon = Monitor.from_bytes(build(cand, certify(cand, key), key, dt=0.05), [key.public_key()])
    a = mon.predicate.assumptions
    assert a.hidden is not None and a.hidden.dims == ["h"] and a.hidden.proved is proved
    assert ("assumed" in mon.predicate.claim) is not proved
    assert any("hidden states stay in H" in t for t in a.statements)
    assert mon.check([0.0]).steps > 0  # the centre of the interval is safe for a while


def test_a_controller_reading_hidden_states_is_bounded_over_h() -> None:
    # u = −x + 2h with h ∈ [−1, 1]: at x = 0.9, ẋ may be +1.1, so x = 1 (the boundary) is
    # reachable in 0.1/1.1 s; with h fixed at 0 it would never be reached
    key = Ed25519PrivateKey.generate()
    cand = to_bytes(controller_reads_hidden())
    mon = Monitor.from_bytes(build(cand, certify(cand, key), key, dt=0.05), [key.public_key()])
    assert mon.check([0.9]).steps <= 2
