"""The cell map, its downsampling and the colouring of the zero-level set."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from abfcert.check.grid import Grid
from abfcert.report.cellmap import CERTIFIED, LEAKING, NOT_A_CELL, CellMap, block_max, coarse_edges
from abfcert.report.field import Plane, Sampled, classified_zero_set
from abfcert.report.plotting import new_figure, styled, to_data_uri


@settings(max_examples=60, deadline=None)
@given(
    arrays(np.uint8, st.tuples(st.integers(1, 40), st.integers(1, 40)), elements=st.integers(0, 4)),
    st.integers(1, 12),
)
def test_block_max_never_hides_a_leak(codes, side):
    small, k = block_max(codes, side)
    assert max(small.shape) <= max(side, 1) or k == 1
    for i in range(small.shape[0]):
        for j in range(small.shape[1]):
            block = codes[i * k : (i + 1) * k, j * k : (j + 1) * k]
            assert small[i, j] == (block.max() if block.size else 0)


def test_coarse_edges_cover_the_domain():
    e = np.linspace(-2.0, 2.0, 11)
    for k in (1, 3, 4, 10, 20):
        c = coarse_edges(e, k)
        assert c[0] == e[0] and c[-1] == e[-1] and np.all(np.diff(c) > 0)
        assert c.size - 1 == -(-10 // k)


def _map(codes, lo=(-1.0, -1.0), hi=(1.0, 1.0)):
    g = Grid.build(list(lo), list(hi), list(codes.shape))
    return CellMap(tuple("xy"[: codes.ndim]), g.edges, codes)


def test_lookup_matches_the_grid_cells():
    rng = np.random.default_rng(1)
    codes = rng.integers(0, 5, size=(7, 5)).astype(np.uint8)
    cm = _map(codes)
    lo, hi = Grid(cm.edges).boxes(np.arange(codes.size))
    inner = 0.5 * (lo + hi)
    assert np.array_equal(cm.lookup(inner), codes.ravel())
    assert cm.lookup(np.array([[1.5, 0.0], [0.0, np.nan]])).tolist() == [NOT_A_CELL, NOT_A_CELL]
    assert cm.lookup(np.array([[1.0, 1.0]]))[0] == codes[-1, -1]  # the closed upper face


def test_plane_of_a_3d_map_is_the_layer_through_the_point():
    codes = np.arange(4 * 3 * 2, dtype=np.uint8).reshape(4, 3, 2) % 5
    g = Grid.build([0.0] * 3, [1.0] * 3, [4, 3, 2])
    cm = CellMap(("x", "y", "z"), g.edges, codes)
    assert np.array_equal(cm.plane(0, 1, {2: 0.9}), codes[:, :, 1])
    assert np.array_equal(cm.plane(0, 2, {1: 0.1}), codes[:, 0, :])
    assert np.array_equal(cm.plane(2, 1, {0: 0.6}), codes[2].T)


def _circle_samples(n=120):
    x = np.linspace(-1, 1, n)
    y = np.linspace(-1, 1, n)
    xx, yy = np.meshgrid(x, y)
    return Sampled(x, y, 0.36 - xx**2 - yy**2)


def test_zero_level_is_blue_only_inside_certified_cells():
    n = 20
    c = (np.arange(n) + 0.5) / n * 2 - 1
    xx, yy = np.meshgrid(c, c, indexing="ij")
    codes = np.where(np.abs(np.hypot(xx, yy) - 0.6) <= 0.15, CERTIFIED, 0).astype(np.uint8)
    codes[(codes == CERTIFIED) & (xx > 0.3)] = LEAKING[0]
    cm = _map(codes)
    groups = classified_zero_set(_circle_samples(), cm, Plane(0, 1, {}))
    assert groups["certified"] and groups["leaking"]
    for line in groups["certified"]:
        assert np.all(cm.lookup(line) == CERTIFIED)
    assert all(np.any(np.isin(cm.lookup(line), LEAKING)) for line in groups["leaking"])
    assert max(line[:, 0].max() for line in groups["certified"]) <= 0.3 + 0.1


def test_zero_level_outside_boundary_cells_is_not_blue():
    cm = _map(np.zeros((10, 10), dtype=np.uint8))  # every cell "outside": the plot is wrong
    groups = classified_zero_set(_circle_samples(), cm, Plane(0, 1, {}))
    assert not groups["certified"] and not groups["leaking"] and groups["unresolved"]


def test_mathtext_in_untrusted_labels_is_shown_literally():
    with styled():
        fig = new_figure(3, 2)
        ax = fig.add_subplot(1, 1, 1)
        for text in ("$\\frac{$", "$\\frac{", "$x$", "a\\$b$", "\\", "$$"):
            label = ax.set_xlabel(text)
            assert label.get_text() == text and not label.get_parse_math()
            assert to_data_uri(fig).startswith("data:image/png;base64,")
