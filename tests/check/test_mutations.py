"""Mutation tests: planted bugs in the checker must make the known-answer tests fail."""

from __future__ import annotations

import numpy as np
import pytest
import test_known_answers as ka

import abfcert.check.bounds as bounds
import abfcert.check.enclosure as enclosure
from abfcert.interval.affine import dot_lower


def _corner_sum(g_lo, g_hi, f_lo, f_hi):  # type: ignore[no-untyped-def]
    """The classic bug: pair lower with lower and upper with upper ("corner sums")."""
    return np.minimum((g_lo * f_lo).sum(axis=-1), (g_hi * f_hi).sum(axis=-1))


def _disturbed_sound() -> bool:
    from cases import disturbed_linear, run
    from property_tools import roots_in_certified_cells_are_sound

    return roots_in_certified_cells_are_sound(run(disturbed_linear()), seed=5, segments=6000)


def test_corner_sum_dot_product_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    assert _disturbed_sound()
    monkeypatch.setattr(bounds, "dot_lower", _corner_sum)
    assert not _disturbed_sound()


def test_dropped_hidden_dimension_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    assert ka.hidden_controller_ok()
    real = bounds.variable_boxes

    def midpoint_hidden(p, lo, hi, w=None):  # type: ignore[no-untyped-def]
        v_lo, v_hi = real(p, lo, hi, w)
        for c in p.hidden_columns:
            m = 0.5 * (p.var_lo[c] + p.var_hi[c])
            v_lo[:, c] = m
            v_hi[:, c] = m
        return v_lo, v_hi

    monkeypatch.setattr(bounds, "variable_boxes", midpoint_hidden)
    assert not ka.hidden_controller_ok()


def test_hidden_faces_with_the_other_hidden_states_fixed_are_caught(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A face proof that fixes the other hidden states to H's centre (instead of their whole
    interval) misses the outflow at w = 1, which needs r > 0.59."""
    import abfcert.check.hidden as hidden

    assert ka.partial_observation_ok()
    real = hidden.variable_boxes

    def centred(p, lo, hi):  # type: ignore[no-untyped-def]
        v_lo, v_hi = real(p, lo, hi)
        for c in p.hidden_columns:
            m = 0.5 * (p.var_lo[c] + p.var_hi[c])
            v_lo[:, c] = m
            v_hi[:, c] = m
        return v_lo, v_hi

    monkeypatch.setattr(hidden, "variable_boxes", centred)
    assert not ka.partial_observation_ok()


def test_dropped_enclosure_check_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    assert ka.enclosure_ok()
    monkeypatch.setattr(
        enclosure,
        "enclosure_failures",
        lambda *a, **k: (np.empty(0, dtype=np.int64), np.empty(0), np.empty(0, dtype=np.int64), 0),
    )
    assert not ka.enclosure_ok()


def test_reference_dot_product_is_the_sum_of_minima() -> None:
    g_lo, g_hi = np.array([[-1.0, 2.0]]), np.array([[1.0, 3.0]])
    f_lo, f_hi = np.array([[-2.0, -1.0]]), np.array([[2.0, 1.0]])
    # min of g·f over the box is −2 + (−3) = −5; corner sums give min(2 − 2, 2 + 3) = 0
    assert dot_lower(g_lo, g_hi, f_lo, f_hi)[0] <= -5.0
    assert _corner_sum(g_lo, g_hi, f_lo, f_hi)[0] > -5.0
